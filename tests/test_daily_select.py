"""--select PATH[JOINT] and PATH/**, and the aliases --mask, --flatten, --sample-by (issue 15 item 4)."""
from __future__ import annotations

import json
import os

import pytest
from pxr import Usd

import keybake
from errorcases import run_cli
from keybake.selection import prim_globs, track_matches

FIX = os.path.join(os.path.dirname(__file__), "..", "fixtures")
SKEL = os.path.join(FIX, "usd", "skel.usda")
NESTED = os.path.join(FIX, "usd", "nested.usda")
ARM = os.path.join(FIX, "examples", "arm.json")


def _labels(path, *select):
    return [t.label for t in keybake.load(path, select=list(select)).tracks]


def _usd_joints(path):
    """The joints of the SkelAnimation, as OpenUSD lists them (the oracle for what [JOINT] can name)."""
    stage = Usd.Stage.Open(path)
    anim = next(p for p in stage.Traverse() if p.GetTypeName() == "SkelAnimation")
    return str(anim.GetPath()), list(anim.GetAttribute("joints").Get())


def test_joint_selection_by_full_path_and_by_last_element():
    anim_path, joints = _usd_joints(SKEL)
    for joint in joints:
        assert _labels(SKEL, f"{anim_path}[{joint}]") == [f"{anim_path}[{joint}]"]
        last = joint.rsplit("/", 1)[-1]
        assert f"{anim_path}[{joint}]" in _labels(SKEL, f"*[{last}]")
    assert _labels(SKEL, anim_path) == [f"{anim_path}[{j}]" for j in joints]  # no bracket: every joint
    assert _labels(SKEL, f"{anim_path}[Hip/*]") == [f"{anim_path}[{j}]" for j in joints if j.startswith("Hip/")]


def test_subtree_selection_includes_the_prim_itself():
    names = [t.name for t in keybake.load(NESTED).tracks]
    root = names[0]
    assert _labels(NESTED, root + "/**") == [n for n in names if n == root or n.startswith(root + "/")]
    assert root not in _labels(NESTED, root + "/*")  # a plain glob keeps its meaning


def test_matching_rules_on_plain_tracks_keep_glob_character_classes():
    assert track_matches("/World/Arm1", None, "/World/Arm[12]")
    assert not track_matches("/World/Arm3", None, "/World/Arm[12]")
    assert track_matches("/A", "hip/knee", "/A[knee]") and not track_matches("/A", "hip/knee", "/A[hip]")
    assert track_matches("/A", "hip", "/A[hip]") and not track_matches("/B", "hip", "/A[hip]")
    assert prim_globs(["/A[knee]", "/W/**"]) == ["/A[knee]", "/A", "/W", "/W/*"]


def test_mask_is_select_and_sample_by_is_step(tmp_path):
    anim_path, joints = _usd_joints(SKEL)
    masked = run_cli(["inspect", SKEL, "--mask", f"{anim_path}[{joints[0]}]", "--json"])
    assert [t["joint"] for t in json.loads(masked.stdout)["tracks"]] == [joints[0]]
    a, b = tmp_path / "a.json", tmp_path / "b.json"
    assert run_cli(["resample", ARM, "-o", a, "--step", "2"]).code == 0
    assert run_cli(["resample", ARM, "-o", b, "--sample-by", "2"]).code == 0
    assert a.read_bytes() == b.read_bytes()
    bad = run_cli(["resample", ARM, "-o", b, "--sample-by", "-1"])
    assert "--step: expected a positive number" in bad.stderr  # messages name the main flag


def test_flatten_is_usd_layout_flatten(tmp_path):
    src = os.path.join(FIX, "usd", "trs.usda")
    a, b = tmp_path / "a.usda", tmp_path / "b.usda"
    assert run_cli(["resample", src, "-o", a, "--usd-layout", "flatten"]).code == 0
    assert run_cli(["resample", src, "-o", b, "--flatten"]).code == 0
    assert a.read_bytes() == b.read_bytes()
    clash = run_cli(["resample", src, "-o", b, "--flatten", "--usd-layout", "overlay"])
    assert clash.code == 2 and "--flatten and --usd-layout overlay contradict" in clash.stderr


@pytest.mark.parametrize("shell", ["bash", "zsh"])
def test_shell_completion_script(shell):
    import subprocess

    from errorcases import keybake_command

    env = dict(os.environ, _KEYBAKE_COMPLETE=f"{shell}_source")
    out = subprocess.run(keybake_command(), env=env, capture_output=True, text=True, timeout=60)
    assert out.returncode == 0 and "_KEYBAKE_COMPLETE" in out.stdout
