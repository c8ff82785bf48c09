"""``usd_ops="euler"``: USD's own evaluation of the bake follows the source between samples (issue 9 item 5).

OpenUSD is the oracle on both sides: the source (a sampled ``orient``, which
USD slerps) and the written rotate op (whose angles USD interpolates
linearly) are evaluated by ``GetLocalTransformation`` at every half frame;
the written bake may depart from the source by no more than the source's
own per-frame step (no 180° jumps between equivalent Euler triples).
"""
from __future__ import annotations

import numpy as np
import pytest
from pxr import Gf, Sdf, Usd, UsdGeom, Vt
from scipy.spatial.transform import Rotation

import keybake
from keybake.formats.usd.read import read_usd
from keybake.model import Animation, Track


def _angle_deg(ma, mb):
    """Angle between the rotation parts of two row-vector USD matrices (scipy, independent of keybake)."""
    ra = Rotation.from_matrix(np.array(ma)[:3, :3].T)
    rb = Rotation.from_matrix(np.array(mb)[:3, :3].T)
    return np.degrees((ra.inv() * rb).magnitude())


def _orient_source(path, quats_xyzw, times):
    layer = Sdf.Layer.CreateNew(str(path))
    layer.timeCodesPerSecond = layer.framesPerSecond = 24
    prim = Sdf.PrimSpec(layer, "Cube", Sdf.SpecifierDef, "Xform")
    attr = Sdf.AttributeSpec(prim, "xformOp:orient", Sdf.ValueTypeNames.Quatd)
    for t, q in zip(times, quats_xyzw):
        layer.SetTimeSample(attr.path, float(t), Gf.Quatd(float(q[3]), Gf.Vec3d(*map(float, q[:3]))))
    order = Sdf.AttributeSpec(prim, "xformOpOrder", Sdf.ValueTypeNames.TokenArray, Sdf.VariabilityUniform)
    order.default = Vt.TokenArray(["xformOp:orient"])
    layer.Save()
    return str(path)


def _worst_midpoint_departure(src, out, prim, times):
    s, o = Usd.Stage.Open(src), Usd.Stage.Open(out)
    xs, xo = UsdGeom.Xformable(s.GetPrimAtPath(prim)), UsdGeom.Xformable(o.GetPrimAtPath(prim))
    worst, step = 0.0, 0.0
    for t0, t1 in zip(times[:-1], times[1:]):
        step = max(step, _angle_deg(xs.GetLocalTransformation(t0), xs.GetLocalTransformation(t1)))
        for u in (0.25, 0.5, 0.75):
            t = t0 + u * (t1 - t0)
            worst = max(worst, _angle_deg(xs.GetLocalTransformation(t), xo.GetLocalTransformation(t)))
        assert _angle_deg(xs.GetLocalTransformation(t0), xo.GetLocalTransformation(t0)) < 1e-4
    return worst, step


RATES = [((7.5, 7.5, 7.5), (0, 0, 0)),  # usdDancingCubes: the same angle on every axis, through gimbal lock
         ((0.4, 13.5, -10.7), (20, -30, 40)), ((-5.1, 8.7, -5.9), (-100, 10, 170)), ((2.8, -7.2, 10.2), (0, 0, 0))]


@pytest.mark.parametrize("order", ["XYZ", "ZXY"])
@pytest.mark.parametrize("rates, start", RATES)
def test_a_tumbling_cube_evaluates_within_the_per_frame_step_between_samples(tmp_path, order, rates, start):
    times = np.arange(0, 60, dtype=float)
    angles = np.outer(times, rates) + start  # degrees per frame about each axis
    rot = Rotation.from_euler(order.lower(), angles, degrees=True)  # extrinsic: USD's rotate<order>
    src = _orient_source(tmp_path / "src.usda", rot.as_quat(), times)
    out = str(tmp_path / "e.usda")
    anim = read_usd(src)
    anim = anim.replace(tracks=[anim.tracks[0].__class__(**{**anim.tracks[0].__dict__, "euler_order": None})])
    keybake.save(anim, out, usd_ops="euler")
    worst, step = _worst_midpoint_departure(src, out, "/Cube", times)
    assert worst <= step, f"USD's evaluation of the bake departs {worst:.3f}° between samples (step {step:.3f}°)"
    assert [t.name for t in read_usd(out).tracks] == ["/Cube"]


def test_a_resampled_spin_of_a_tilted_axis_has_no_jump(tmp_path):
    times = np.arange(0, 97, 4, dtype=float)
    axis = np.array([0.3, -0.8, 0.52])
    rot = Rotation.from_rotvec(np.radians(15 * times)[:, None] * axis / np.linalg.norm(axis))
    src = _orient_source(tmp_path / "tilt.usda", rot.as_quat(), times)
    baked = keybake.resample(read_usd(src), fps=24)
    out = str(tmp_path / "t.usda")
    keybake.save(baked, out, usd_ops="euler")
    worst, step = _worst_midpoint_departure(src, out, "/Cube", baked.tracks[0].times.tolist())
    assert worst <= step + 1e-6


def test_authored_angles_that_do_not_reproduce_the_rotation_are_not_written(tmp_path):
    times = np.array([0.0, 1.0, 2.0])
    q = Rotation.from_euler("z", np.array([[0], [90], [180]]), degrees=True).as_quat()[:, [3, 0, 1, 2]]
    wrong = np.zeros((3, 3))  # claims no rotation at all
    anim = Animation(tracks=[Track("/A", times, rotation=q, euler=wrong, euler_order="XYZ")])
    out = str(tmp_path / "w.usda")
    keybake.save(anim, out, usd_ops="euler")
    stage = Usd.Stage.Open(out)
    xf = UsdGeom.Xformable(stage.GetPrimAtPath("/A"))
    for t, want in zip(times, Rotation.from_quat(q[:, [1, 2, 3, 0]])):
        got = Rotation.from_matrix(np.array(xf.GetLocalTransformation(t))[:3, :3].T)
        assert np.degrees((got.inv() * want).magnitude()) < 1e-4


def test_authored_angles_that_reproduce_are_kept_multi_turn_and_all(tmp_path):
    times = np.array([0.0, 1.0, 2.0])
    euler = np.array([[0, 0, 0], [0, 0, 400], [0, 0, 800]], float)
    q = Rotation.from_euler("z", euler[:, 2:], degrees=True).as_quat()[:, [3, 0, 1, 2]]
    anim = Animation(tracks=[Track("/A", times, rotation=q, euler=euler, euler_order="XYZ")])
    out = str(tmp_path / "k.usda")
    keybake.save(anim, out, usd_ops="euler")
    stage = Usd.Stage.Open(out)
    assert stage.GetPrimAtPath("/A").GetAttribute("xformOp:rotateXYZ").Get(2.0)[2] == 800
