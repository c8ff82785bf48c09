"""``keybake skin IN -o NAME_####.ply|obj|glb``: one mesh file per sample, world space, read back with trimesh.

Oracle: the world positions of ``UsdSkel.BakeSkinning``'s points (on a copy
of the stage) at the same times; faces: two triangles per quad of the
Meshes' own polygons.
"""
from __future__ import annotations

import os

import numpy as np
import pytest
import trimesh
from pxr import UsdGeom

from keybake.errors import KeybakeError
from keybake.skin.sequence import sequence_paths
from test_skin_cli import run_main
from test_skin_usd import authored_times, fixture, usd_baked, world_points


@pytest.mark.parametrize("ext", ["ply", "obj", "glb"])
def test_sequence_files_hold_bakeskinnings_world_points(tmp_path, capsys, ext):
    src = fixture("tube.usda")
    times = authored_times(src)
    out = tmp_path / "frames"
    out.mkdir()
    code, err = run_main(capsys, "skin", src, "-o", out / f"tube_###.{ext}", "--method", "source",
                         "--times", ",".join(map(repr, times.tolist())), "-q")
    assert code == 0, err
    files = sorted(os.listdir(out))
    assert files == [f"tube_{i:03d}.{ext}" for i in range(len(times))]
    oracle = usd_baked(src, tmp_path)
    expected = np.concatenate([world_points(oracle, p, times) for p in ("/World/Char/Tube", "/World/Char/Box")], axis=1)
    size = np.ptp(expected.reshape(-1, 3), axis=0).max()
    for i, name in enumerate(files):
        mesh = trimesh.load(str(out / name), process=False, force="mesh")
        assert np.abs(mesh.vertices - expected[i]).max() < 1e-5 * size, name
    mesh = trimesh.load(str(out / files[0]), process=False, force="mesh")
    assert len(mesh.faces) == 2 * (8 * 12) + 2 * 6  # tube quads and box quads, two triangles each


def test_curves_are_left_out_with_a_warning(tmp_path, capsys):
    code, err = run_main(capsys, "skin", fixture("lbs.usda"), "-o", tmp_path / "f_#.obj", "--fps", "6")
    assert code == 0
    assert "/Root/Curves: not a Mesh (no faces): left out of the mesh sequence" in err
    assert "/Root/Sphere: baked as a transform, not points: left out of the mesh sequence" in err


def test_sequence_names():
    assert sequence_paths("out/a_##_v#.ply", 3) == [os.path.join("out", f"a_##_v{i}.ply") for i in range(3)]
    assert sequence_paths("b_#.glb", 12)[11] == "b_11.glb"
    with pytest.raises(KeybakeError, match="expected a mesh-sequence name"):
        sequence_paths("b.ply", 2)


def test_missing_folder_is_refused_before_baking(tmp_path, capsys):
    code, err = run_main(capsys, "skin", fixture("lbs.usda"), "-o", tmp_path / "no" / "f_#.ply")
    assert code == 2 and "output folder does not exist" in err
    assert os.listdir(tmp_path) == []


def test_a_skel_space_sequence_holds_bakeskinnings_points_in_the_skeletons_space(tmp_path, capsys):
    from test_skin_usd import _skel_from_world

    src = fixture("tube.usda")
    times = authored_times(src)
    code, err = run_main(capsys, "skin", src, "-o", tmp_path / "t_#.ply", "--method", "source", "--space", "skel",
                         "--times", ",".join(map(repr, times.tolist())), "-q")
    assert code == 0, err
    oracle = usd_baked(src, tmp_path)
    expected = np.concatenate([_skel_from_world(oracle, "/World/Char/Skel", times, world_points(oracle, p, times))
                               for p in ("/World/Char/Tube", "/World/Char/Box")], axis=1)
    size = np.ptp(expected.reshape(-1, 3), axis=0).max()
    for i in range(len(times)):
        mesh = trimesh.load(str(tmp_path / f"t_{i}.ply"), process=False, force="mesh")
        assert np.abs(mesh.vertices - expected[i]).max() < 1e-5 * size
