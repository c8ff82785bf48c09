"""Core errors name library parameters (``fps``), or the source's metadata when the caller gave nothing.

The command line prints its flag for each parameter (``--fps``); a range
that runs backwards only because of the file's own start/end time codes
names ``endTimeCode`` and the file, not a flag the user never typed.
"""
from __future__ import annotations

import json

import pytest

import keybake
from errorcases import assert_one_error, run_cli
from helpers import doc_from_arrays

KEYS = dict(times=[0.0, 24.0], translation=[[0.0, 0, 0], [1.0, 0, 0]])


def _file(tmp_path, **timing):
    path = tmp_path / "shot.json"
    path.write_text(json.dumps(doc_from_arrays(dict(name="/A", **KEYS), **timing)))
    return path


@pytest.mark.parametrize("kwargs, param", [
    (dict(fps=0), "fps"), (dict(step=-1), "step"), (dict(fps=24, step=1), "step"), (dict(times=[]), "times"),
    (dict(times=[1, 2], fps=3), "times"), (dict(start=float("nan")), "start"), (dict(end=-5), "end"),
    (dict(method="bezier"), "method"), (dict(extrapolate="mirror"), "extrapolate"), (dict(max_samples=0), "max_samples"),
])
def test_library_errors_carry_the_keyword_name(kwargs, param):
    anim = keybake.Animation(tracks=[keybake.Track(name="/A", **KEYS)])
    with pytest.raises(keybake.KeybakeError) as e:
        keybake.resample(anim, **kwargs)
    assert e.value.param == param and e.value.where is None
    assert e.value.location() == param


def test_file_whose_start_is_after_its_end_names_end_time_code(tmp_path):
    path = _file(tmp_path, start=10, end=0)
    with pytest.raises(keybake.KeybakeError) as e:
        keybake.resample(keybake.load(str(path)))
    assert e.value.param is None and e.value.where == "endTimeCode" and e.value.file == str(path)
    line = assert_one_error(run_cli(["resample", path, "-o", tmp_path / "out.json"]))
    assert line == (f"keybake: error: {path}: endTimeCode: expected an end >= the start (startTimeCode, 10), got 0")
    assert not (tmp_path / "out.json").exists()
    # an explicit --end repairs it
    assert run_cli(["resample", path, "-o", tmp_path / "out.json", "--end", "24"]).code == 0


def test_start_after_the_sources_end_names_start(tmp_path):
    path = _file(tmp_path, end=24)
    assert_one_error(run_cli(["resample", path, "-o", tmp_path / "out.json", "--start", "30"]),
                     "keybake: error: --start: expected a start <= the end (endTimeCode, 24), got 30")
    no_end = _file(tmp_path)
    assert_one_error(run_cli(["resample", no_end, "-o", tmp_path / "out.json", "--start", "30"]),
                     "keybake: error: --start: expected a start <= the end (the last key, 24), got 30")


def test_explicit_end_before_start_still_names_end(tmp_path):
    path = _file(tmp_path)
    assert_one_error(run_cli(["resample", path, "-o", tmp_path / "out.json", "--start", "10", "--end", "5"]),
                     "keybake: error: --end: expected an end >= the start (10), got 5")


def test_interpolation_overflow_names_file_track_time_and_method(tmp_path):
    """Keys near the top of the doubles: the screw path leaves them; the refusal says where, in fields."""
    path = tmp_path / "big.json"
    path.write_text(json.dumps(doc_from_arrays(dict(
        name="/A", times=[0.0, 24.0], translation=[[1e308, 1e308, 0.0], [-1e308, 1e308, 0.0]],
        rotation=[[1.0, 0, 0, 0], [0.0, 0, 0, 1]]))))
    with pytest.raises(keybake.KeybakeError) as e:
        keybake.resample(keybake.load(str(path)), method="screw")
    err = e.value
    assert (err.file, err.track, err.param) == (str(path), "/A", "method") and 0 <= err.time <= 24
    assert "screw" in err.what
