"""Mesh sequences (``keybake skin -o frames/body_####.ply``) are written all or nothing.

Found by the adversarial pass: a frame that cannot be written (here a
folder in its place) used to leave the frames before it written, mixing a
new run with an old one.  The oracle is the folder's bytes before and after.
"""
from __future__ import annotations

import os

import pytest

from errorcases import Result, assert_one_error, folder_state, run_cli, temp_leftovers
from keybake.formats.atomic import atomic_outputs
from test_skin_usd import fixture


def _refused(result, *pieces):
    """One error line (the fixture's prims left out of a mesh sequence are warned about first)."""
    errors = "".join(line + "\n" for line in result.stderr.splitlines() if not line.startswith("keybake: warning:"))
    return assert_one_error(Result(result.code, result.stdout, errors), *pieces)


def _failing_frame(folder, index=3):
    os.makedirs(os.path.join(folder, f"x_{index:04d}.ply"))


def test_a_frame_that_cannot_be_written_leaves_no_frame(tmp_path):
    _failing_frame(tmp_path)
    result = run_cli(["skin", fixture("dqs.usda"), "-o", str(tmp_path / "x_####.ply"), "--fps", "5"])
    _refused(result, "x_0003.ply", "is a directory")
    assert sorted(os.listdir(tmp_path)) == ["x_0003.ply"]


def test_a_failed_run_changes_no_frame_of_an_earlier_one(tmp_path):
    ok = run_cli(["skin", fixture("dqs.usda"), "-o", str(tmp_path / "x_####.ply"), "--fps", "5"])
    assert ok.code == 0, ok.stderr
    os.remove(tmp_path / "x_0005.ply")
    _failing_frame(tmp_path, 5)
    before = folder_state(tmp_path)
    result = run_cli(["skin", fixture("dqs.usda"), "-o", str(tmp_path / "x_####.ply"), "--fps", "5",
                      "--skinning", "lbs"])  # other points
    _refused(result, "x_0005.ply")
    assert folder_state(tmp_path) == before
    assert temp_leftovers(tmp_path) == []


def test_atomic_outputs_renames_only_when_every_file_was_written(tmp_path):
    finals = [str(tmp_path / f"f{i}.txt") for i in range(3)]
    (tmp_path / "f1.txt").write_text("old")
    with pytest.raises(RuntimeError):
        with atomic_outputs(finals) as temps:
            for i, tmp in enumerate(temps):
                with open(tmp, "w") as f:
                    f.write("new")
                if i == 2:
                    raise RuntimeError("disk full")
    assert sorted(os.listdir(tmp_path)) == ["f1.txt"] and (tmp_path / "f1.txt").read_text() == "old"
    with atomic_outputs(finals) as temps:
        for tmp in temps:
            with open(tmp, "w") as f:
                f.write("new")
    assert [open(f).read() for f in finals] == ["new"] * 3


def test_skin_refuses_stdin_by_name(tmp_path):
    """Found: ``cat rig.usda | keybake skin - -o out.usda`` said 'Failed to open layer @-@'."""
    with open(fixture("dqs.usda"), "rb") as f:
        result = run_cli(["skin", "-", "-o", "out.usda"], input=f.read(), cwd=str(tmp_path))
    assert_one_error(result, "keybake: error: -: expected a USD or glTF file path, got standard input")
    assert os.listdir(tmp_path) == []


def test_skin_refuses_an_output_that_is_a_sublayer_of_its_input(tmp_path):
    """Found: ``keybake skin wrap.usda -o rig.usda`` (wrap sublayers rig) replaced the rig with an overlay
    sublayering wrap.usda, a cycle; exit 0."""
    import shutil

    from errorcases import folder_state

    shutil.copy(fixture("dqs.usda"), tmp_path / "rig.usda")
    (tmp_path / "wrap.usda").write_text("#usda 1.0\n(\n    subLayers = [@./rig.usda@]\n)\n")
    before = folder_state(tmp_path)
    result = run_cli(["skin", "wrap.usda", "-o", "rig.usda", "--fps", "5"], cwd=str(tmp_path))
    _refused(result, "keybake: error: rig.usda: the output is a layer of the input")
    assert folder_state(tmp_path) == before
