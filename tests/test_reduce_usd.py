"""``keybake reduce`` on USD: OpenUSD's own world transforms of the input and the output stay within D.

The oracle opens both stages with pxr and asks ``ComputeLocalToWorldTransform``
at every time sample of the input, then moves the six shell points with
those matrices (row-vector, as USD stores them).
"""
from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest

pxr = pytest.importorskip("pxr")
from pxr import Usd, UsdGeom  # noqa: E402

FIXTURES = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "fixtures", "usd")
KEYBAKE = [sys.executable, "-m", "keybake"]


def _world(path, prim_paths, times):
    stage = Usd.Stage.Open(path)
    out = {}
    for p in prim_paths:
        xf = UsdGeom.Xformable(stage.GetPrimAtPath(p))
        out[p] = np.array([np.array(xf.ComputeLocalToWorldTransform(Usd.TimeCode(t))) for t in times])
    return out


def _animated_prims(path):
    stage = Usd.Stage.Open(path)
    return [str(p.GetPath()) for p in stage.Traverse()
            if p.IsA(UsdGeom.Xformable) and UsdGeom.Xformable(p).TransformMightBeTimeVarying()]


def _scaled_stage(path):
    """A static, scaled and turned /World (not a track) holding an animated /World/Arm (#278's root scale)."""
    from pxr import Gf

    stage = Usd.Stage.CreateNew(path)
    world = UsdGeom.Xform.Define(stage, "/World")
    world.AddScaleOp().Set(Gf.Vec3f(100, 100, 100))
    world.AddRotateZOp().Set(30.0)
    arm = UsdGeom.Xform.Define(stage, "/World/Arm")
    tr, rot = arm.AddTranslateOp(), arm.AddRotateXYZOp()
    for t in range(49):  # smooth motion, keyed every frame: reducing it leaves a real error
        x, ang = 2.0 * np.sin(t / 7.0), 60.0 * np.sin(t / 11.0)
        tr.Set(Gf.Vec3d(x, 0.5 * x, 0), float(t))
        rot.Set(Gf.Vec3f(ang, 0.5 * ang, 0), float(t))
    stage.GetRootLayer().Save()
    return path


@pytest.mark.parametrize("fixture", ["trs.usda", "nested.usda", "scaled"])
def test_reduced_usd_plays_within_the_tolerance_in_openusd(tmp_path, fixture):
    baked, reduced = str(tmp_path / "baked.usda"), str(tmp_path / "reduced.usda")
    source = _scaled_stage(str(tmp_path / "scaled.usda")) if fixture == "scaled" else os.path.join(FIXTURES, fixture)
    r = subprocess.run([*KEYBAKE, "resample", source, "-o", baked, "--fps", "96"],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    tol, shell = 0.01, 3.0
    r = subprocess.run([*KEYBAKE, "reduce", baked, "-o", reduced, "--tolerance", str(tol), "--shell", str(shell)],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    prims = _animated_prims(baked)
    assert prims
    stage = Usd.Stage.Open(baked)
    times = np.array(sorted({t for p in prims for op in UsdGeom.Xformable(stage.GetPrimAtPath(p)).GetOrderedXformOps()
                             for t in op.GetTimeSamples()}))
    # at the bake's own sample times: between two of its dense quaternion samples OpenUSD's interpolation
    # departs from slerp (nested.usda at 96 fps: 0.33 deg instead of 0.23 deg halfway), a source-fidelity
    # matter that --method source measures, not the reduction's
    a, b = _world(baked, prims, times), _world(reduced, prims, times)
    pts = np.concatenate([np.eye(3), -np.eye(3)]) * shell
    hom = np.concatenate([pts, np.ones((6, 1))], axis=1)  # row vectors: p' = p · M
    for p in prims:
        moved = hom @ a[p] - hom @ b[p]  # (m, 6, 4)
        assert np.linalg.norm(moved[..., :3], axis=-1).max() <= tol * (1 + 1e-6), p
    stage_b = Usd.Stage.Open(reduced)
    samples = [len(op.GetTimeSamples()) for p in prims
               for op in UsdGeom.Xformable(stage_b.GetPrimAtPath(p)).GetOrderedXformOps()]
    assert max(samples) < len(times) // 2  # far fewer samples than the 96 fps bake
