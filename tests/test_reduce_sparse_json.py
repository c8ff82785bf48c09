"""JSON writer option ``sparse``: a channel constant over a track is one row, read back unchanged."""
from __future__ import annotations

import json

import numpy as np
import pytest

import keybake


def _anim():
    times = np.arange(6.0)
    moving = np.c_[times, np.zeros(6), np.zeros(6)]
    almost = np.ones((6, 3))
    almost[3] += 1e-9  # not constant within 1e-12
    return keybake.Animation(tracks=[
        keybake.Track(name="/a", times=times, translation=moving, scale=[2.0, 2.0, 2.0]),
        keybake.Track(name="/b", times=times, translation=[5.0, 6.0, 7.0], scale=almost),
    ])


@pytest.mark.parametrize("sparse", [True, False])
def test_sparse_writes_constant_channels_once_and_reads_back_the_same(tmp_path, sparse):
    anim = _anim()
    path = tmp_path / "out.json"
    keybake.save(anim, str(path), sparse=sparse)
    doc = json.loads(path.read_text())
    rows = {t["name"]: {k: len(t[k]) for k in ("translation", "rotation", "scale")} for t in doc["tracks"]}
    if sparse:
        assert rows == {"/a": {"translation": 6, "rotation": 1, "scale": 1},
                        "/b": {"translation": 1, "rotation": 1, "scale": 6}}
    else:
        assert all(n == 6 for r in rows.values() for n in r.values())
    back = keybake.load(str(path))
    for a, b in zip(anim.tracks, back.tracks):
        for name in ("times", "translation", "rotation", "scale"):
            np.testing.assert_array_equal(getattr(a, name), getattr(b, name))


def test_sparse_to_stdout_matches_the_file(tmp_path):
    from keybake.formats.json_format import dumps_json

    path = tmp_path / "out.json"
    keybake.save(_anim(), str(path), sparse=True)
    assert path.read_bytes() == dumps_json(_anim(), sparse=True)
