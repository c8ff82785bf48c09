"""The error catalogue's pattern for USD outputs (issue 10 bullets 1 and 3).

Each hostile case runs ``keybake`` and asserts: exit 2, exactly one
``keybake: error: FILE: WHERE: WHAT`` line naming the output and the track
(and time where there is one), no traceback, every pre-existing file in the
folder byte-for-byte unchanged and no temporary file left.  A representative
subset also runs as a real subprocess.
"""
from __future__ import annotations

import json
import os
import shutil

import pytest

try:
    from errorcases import PRECIOUS, assert_one_error, run_cli, run_subprocess, temp_leftovers
except ImportError:  # pragma: no cover
    from .errorcases import PRECIOUS, assert_one_error, run_cli, run_subprocess, temp_leftovers

FIXTURES = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "fixtures", "usd")


def _doc(*tracks):
    return {"format": "keybake", "version": 1, "timeCodesPerSecond": 24, "framesPerSecond": 24,
            "tracks": [{"times": [0, 1], **t} for t in tracks]}


def _json_case(*tracks, args=()):
    def make(folder):
        (folder / "in.json").write_text(json.dumps(_doc(*tracks)))
        return ["convert", "in.json", "-o", "out.usda", *args]
    return make


def _usd_case(name, args):
    def make(folder):
        shutil.copy(os.path.join(FIXTURES, "trs.usda"), folder / name)
        return ["resample", name, *args]
    return make


CASES = {
    "variant-selection-name": (_json_case({"name": "/World{v=a}Arm"}), ["out.usda", "/World{v=a}Arm", "prim path"]),
    "newline-name-merging-with-prefix": (_json_case({"name": "/A"}, {"name": "/A\nB"}), ["out.usda", "prim path"]),
    "relative-name": (_json_case({"name": "Arm"}), ["out.usda: Arm:", "absolute USD prim path"]),
    "property-path-name": (_json_case({"name": "/A.b"}), ["out.usda: /A.b:", "prim path"]),
    "xform-and-skel-on-one-path": (_json_case({"name": "/A"}, {"name": "/A", "joint": "Hip"}),
                                   ["out.usda", "got both at /A"]),
    "joint-with-space": (_json_case({"name": "/Anim", "joint": "Left Hip"}),
                         ["out.usda: /Anim[Left Hip]:", "joint path like Hip/Knee"]),
    "float-overflow": (_json_case({"name": "/A", "translation": [[0, 0, 0], [1e39, 0, 0]]}, args=["--precision", "float"]),
                       ["out.usda: /A: translation t=1:", "float holds", "1e+39"]),
    "half-overflow-skel-scale": (_json_case({"name": "/Anim", "joint": "Hip", "scale": [[1, 1, 1], [1e5, 1, 1]]}),
                                 ["out.usda: /Anim[Hip]: scale t=1:", "half holds", "100000.0"]),
    "half-underflow-skel-scale": (_json_case({"name": "/Anim", "joint": "Hip", "scale": [[1, 1, 1], [1e-8, 1, 1]]}),
                                  ["out.usda: /Anim[Hip]: scale t=1:", "round to 0", "1e-08"]),
    "delta-onto-input": (_usd_case("out.usda", ["-o", "out.usda", "--usd-layout", "delta"]),
                         ["out.usda:", "the output is the input", "--usd-layout flatten"]),
    "newline-in-input-name": (_usd_case("in\nput.usda", ["-o", "out.usda"]),
                              ["out.usda:", "control character", "--usd-layout flatten"]),
}
SUBPROCESS = {"variant-selection-name", "half-overflow-skel-scale", "delta-onto-input"}


def _snapshot(folder):
    out = folder / "out.usda"
    if not out.exists():
        out.write_bytes(PRECIOUS)
    return {p: (folder / p).read_bytes() for p in os.listdir(folder)}


@pytest.mark.parametrize("case", sorted(CASES))
def test_hostile_usd_output_is_refused_and_nothing_is_touched(tmp_path, case):
    make, pieces = CASES[case]
    args = make(tmp_path)
    before = _snapshot(tmp_path)
    result = run_cli(args, cwd=str(tmp_path))
    assert_one_error(result, *pieces)
    assert {p: (tmp_path / p).read_bytes() for p in os.listdir(tmp_path)} == before
    assert temp_leftovers(tmp_path) == []


@pytest.mark.parametrize("case", sorted(SUBPROCESS))
def test_hostile_usd_output_as_a_real_process(tmp_path, case):
    make, pieces = CASES[case]
    args = make(tmp_path)
    before = _snapshot(tmp_path)
    result = run_subprocess(args, cwd=str(tmp_path))
    assert_one_error(result, *pieces)
    assert {p: (tmp_path / p).read_bytes() for p in os.listdir(tmp_path)} == before
    assert temp_leftovers(tmp_path) == []
