"""glTF key times read back on the time codes they were written at (found by the adversarial pass).

glTF stores seconds as float32: a JSON key at time code 10 written to
``.glb`` (10/24 s) read back as 9.99999976, so ``--times 0,5,10`` dropped
the sample at 10 as "outside [0, 10]" (exit 0, one sample lost).  The
oracle is the JSON the keys came from, and numpy's float32 rounding.
"""
from __future__ import annotations

import json

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from errorcases import run_cli
from keybake.formats.gltf.read import time_codes


def _doc(times):
    n = len(times)
    return {"format": "keybake", "version": 1, "timeCodesPerSecond": 24, "tracks": [
        {"name": "/A", "times": times, "translation": [[float(i), 0, 0] for i in range(n)]}]}


def test_a_key_at_time_code_10_survives_a_glb_round_trip(tmp_path):
    (tmp_path / "t.json").write_text(json.dumps(_doc([0, 10])))
    assert run_cli(["resample", "t.json", "-o", "t.glb", "--times", "0,5,10"], cwd=str(tmp_path)).code == 0
    result = run_cli(["resample", "t.glb", "-o", "back.json", "--times", "0,5,10", "--method", "source"],
                     cwd=str(tmp_path))
    assert result.code == 0 and result.stderr == "", result.stderr
    (track,) = json.loads((tmp_path / "back.json").read_text())["tracks"]
    assert track["times"] == [0, 5, 10]
    np.testing.assert_allclose(np.array(track["translation"])[:, 0], [0, 0.5, 1], rtol=0, atol=1e-6)


@settings(max_examples=200, deadline=None)
@given(codes=st.lists(st.integers(0, 10 ** 7), min_size=1, max_size=20, unique=True),
       tcps=st.sampled_from([24.0, 25.0, 30.0, 60.0, 23.976, 1000.0]))
def test_time_codes_on_a_thousandth_grid_come_back_exactly(codes, tcps):
    want = np.sort(np.array(codes, dtype=np.float64)) / 1000.0
    stored = (want / tcps).astype(np.float32).astype(np.float64)  # what a glTF file holds
    got = time_codes(stored, tcps)
    # exact where float32 seconds can tell the grid's neighbours apart, else the plain product
    distinct = ((np.float32((want + 0.001) / tcps) != np.float32(want / tcps))
                & (np.float32((want - 0.001) / tcps) != np.float32(want / tcps)))
    assert np.all(got[distinct] == want[distinct])
    assert np.all(np.abs(got - stored * tcps) <= np.abs(stored) * tcps * 2.0 ** -23 + 1e-300)


def test_times_off_the_grid_are_seconds_times_tcps():
    stored = np.array([np.float32(0.123456)], dtype=np.float64)
    assert time_codes(stored, 24.0).tolist() == (stored * 24.0).tolist()
