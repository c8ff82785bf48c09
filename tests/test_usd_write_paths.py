"""Every USD output reopens: sublayer paths from where the file really lands (issue 10).

OpenUSD is the oracle: each written overlay is opened by ``Usd.Stage.Open``
(from its real location, through the symlink it was written through, and
from another working folder) and must show the input's static prims and the
baked animation with no composition error.
"""
from __future__ import annotations

import os
import shutil

import numpy as np
import pytest
from pxr import Sdf, Usd, UsdGeom

import keybake
from keybake.errors import KeybakeError
from keybake.formats.usd.read import read_usd

try:
    from errorcases import assert_one_error, run_cli
except ImportError:  # pragma: no cover
    from .errorcases import assert_one_error, run_cli

FIXTURES = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "fixtures", "usd")


def _input(folder, name="trs.usda"):
    os.makedirs(folder, exist_ok=True)
    path = os.path.join(str(folder), name)
    shutil.copy(os.path.join(FIXTURES, "trs.usda"), path)
    return path


def assert_opens_whole(path, src):
    """The overlay at ``path`` shows the input's static prims and plays the source's keys."""
    stage = Usd.Stage.Open(str(path))
    assert stage.GetCompositionErrors() == []
    assert stage.GetPrimAtPath("/World/Ground").IsA(UsdGeom.Cube), f"{path}: the sublayer did not resolve"
    src_stage = Usd.Stage.Open(src)
    for t in (0.0, 12.0, 24.0, 48.0):
        got = UsdGeom.Xformable(stage.GetPrimAtPath("/World/Box")).GetLocalTransformation(t)
        want = UsdGeom.Xformable(src_stage.GetPrimAtPath("/World/Box")).GetLocalTransformation(t)
        np.testing.assert_allclose(np.array(got), np.array(want), atol=1e-6)


def test_overlay_written_through_a_symlink_in_another_folder_opens_at_its_target_and_link(tmp_path):
    src = _input(tmp_path / "in")
    (tmp_path / "real" / "deep").mkdir(parents=True)
    (tmp_path / "links").mkdir()
    target = tmp_path / "real" / "deep" / "out.usda"
    target.write_text("#usda 1.0\n")
    link = tmp_path / "links" / "out.usda"
    link.symlink_to(target)
    keybake.save(read_usd(src), str(link))
    assert link.is_symlink() and os.path.realpath(link) == str(target)
    assert_opens_whole(target, src)
    assert_opens_whole(link, src)


def test_overlay_through_a_symlinked_folder_at_the_same_depth_stays_relative(tmp_path):
    src = _input(tmp_path / "in")
    (tmp_path / "real").mkdir()
    (tmp_path / "alias").symlink_to(tmp_path / "real")
    out = tmp_path / "alias" / "out.usda"
    keybake.save(read_usd(src), str(out))
    assert list(Sdf.Layer.FindOrOpen(str(out)).subLayerPaths) == ["../in/trs.usda"]
    assert_opens_whole(out, src)
    assert_opens_whole(tmp_path / "real" / "out.usda", src)


def test_stdout_overlay_opens_wherever_the_shell_puts_it(tmp_path):
    src = _input(tmp_path / "adv" / "repro")
    (tmp_path / "out").mkdir()
    result = run_cli(["resample", "adv/repro/trs.usda", "-o", "-", "--output-format", "usd"], cwd=str(tmp_path))
    assert result.code == 0, result.stderr
    saved = tmp_path / "out" / "so.usda"
    saved.write_bytes(result.stdout)
    assert list(Sdf.Layer.FindOrOpen(str(saved)).subLayerPaths) == [src]  # absolute, as documented
    old = os.getcwd()
    try:
        os.chdir(str(tmp_path / "out"))
        assert_opens_whole("so.usda", src)
    finally:
        os.chdir(old)
    assert_opens_whole(saved, src)


@pytest.mark.parametrize("name", ["a@b.usda", "a@@@b.usda", "with space.usda", "quo\"te.usda", "it's.usda",
                                  "Grüße.usda", "brace{x}.usda", "hash#1.usda", "back\\slash.usda"])
def test_input_names_usd_asset_paths_can_carry_give_a_working_overlay(tmp_path, name):
    src = _input(tmp_path / "in", name)
    out = tmp_path / "out.usda"
    result = run_cli(["resample", src, "-o", str(out)])
    assert result.code == 0, result.stderr
    assert_opens_whole(out, src)
    anim = read_usd(str(out))  # keybake reopens it too
    assert [t.name for t in anim.tracks] == ["/World/Box"]


@pytest.mark.parametrize("name", ["new\nline.usda", "tab\there.usda", "bell\x07.usda"])
def test_input_names_with_control_characters_are_refused_for_overlays_and_flatten_works(tmp_path, name):
    src = _input(tmp_path / "in", name)
    out = tmp_path / "out.usda"
    result = run_cli(["resample", src, "-o", str(out)])
    assert_one_error(result, str(out), "control character", "--usd-layout flatten")
    assert not out.exists() and os.listdir(tmp_path) == ["in"]
    result = run_cli(["resample", src, "-o", str(out), "--usd-layout", "flatten"])
    assert result.code == 0, result.stderr
    stage = Usd.Stage.Open(str(out))
    assert stage.GetPrimAtPath("/World/Ground").IsA(UsdGeom.Cube)
    assert len(read_usd(str(out)).tracks) == 1


@pytest.mark.parametrize("layout", ["delta", "overlay"])
def test_delta_or_overlay_onto_the_input_is_refused_and_the_input_kept(tmp_path, layout):
    src = _input(tmp_path)
    before = open(src, "rb").read()
    result = run_cli(["resample", src, "-o", src, "--usd-layout", layout])
    assert_one_error(result, src, "the output is the input", "--usd-layout flatten")
    assert open(src, "rb").read() == before
    assert sorted(os.listdir(tmp_path)) == ["trs.usda"]


def test_delta_onto_the_input_through_a_symlink_or_dot_path_is_refused(tmp_path):
    src = _input(tmp_path / "in")
    before = open(src, "rb").read()
    (tmp_path / "link.usda").symlink_to(src)
    for out in (str(tmp_path / "link.usda"), str(tmp_path / "in" / "." / "trs.usda")):
        result = run_cli(["resample", src, "-o", out, "--usd-layout", "delta"])
        assert_one_error(result, "the output is the input")
        assert open(src, "rb").read() == before


@pytest.mark.parametrize("layout", ["delta", "overlay"])
def test_output_onto_a_sublayer_of_the_input_is_refused(tmp_path, layout):
    for name in ("offset.usda", "offset_sub.usda"):
        shutil.copy(os.path.join(FIXTURES, name), tmp_path / name)
    sub = tmp_path / "offset_sub.usda"
    before = sub.read_bytes()
    with pytest.raises(KeybakeError, match=r"a layer of the input .*usd_layout flatten") as e:
        keybake.save(read_usd(str(tmp_path / "offset.usda")), str(sub), usd_layout=layout)
    assert e.value.file == str(sub)
    assert sub.read_bytes() == before


def test_flatten_onto_the_input_replaces_it_with_the_whole_baked_scene(tmp_path):
    src = _input(tmp_path)
    anim = read_usd(src)
    keybake.save(anim, src, usd_layout="flatten")
    stage = Usd.Stage.Open(src)
    assert stage.GetPrimAtPath("/World/Ground").IsA(UsdGeom.Cube)
    assert read_usd(src).tracks[0].times.tolist() == anim.tracks[0].times.tolist()
