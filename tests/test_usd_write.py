"""USD writing: reopen every output with OpenUSD and compare its evaluation."""
from __future__ import annotations

import os

import numpy as np
import pytest
from pxr import Sdf, Usd, UsdGeom, UsdSkel

from keybake.errors import KeybakeError
from keybake.formats.usd.read import read_usd
from keybake.formats.usd.write import write_usd
from usdhelpers import validation_errors
from keybake.matrix import matrix_from_trs
from keybake.model import Animation, Track
from keybake.euler import quat_from_euler

FIXTURES = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "fixtures", "usd")
XFORM_FIXTURES = ["trs.usda", "euler.usda", "pivot.usda", "matrix.usda", "nested.usda", "offset.usda", "fps48.usda"]
TOL = {"double": 1e-12, "float": 1e-5}


def fx(name):
    return os.path.join(FIXTURES, name)


def write(anim, path, **options):
    write_usd(anim, str(path), final_path=str(path), **options)
    return str(path)


def composed(path, layout, anim):
    """The stage a user sees: a delta is meant to be layered over its source."""
    if layout != "delta" or anim.source_path is None:
        return Usd.Stage.Open(path)
    root = Sdf.Layer.CreateAnonymous(".usda")
    root.timeCodesPerSecond = anim.time_codes_per_second  # else USD rescales the sublayers' time
    root.subLayerPaths = [path, anim.source_path]
    return Usd.Stage.Open(root)


def expected_matrices(track, ops):
    if ops == "euler" and track.euler is not None:
        return matrix_from_trs(track.translation, quat_from_euler(track.euler, track.euler_order), track.scale)
    return matrix_from_trs(track.translation, track.rotation, track.scale)


def assert_evaluates_to(stage, anim, ops, tol):
    for track in anim.tracks:
        if track.joint is not None:
            continue
        xf = UsdGeom.Xformable(stage.GetPrimAtPath(track.name))
        got = np.array([np.array(xf.GetLocalTransformation(Usd.TimeCode(t))).T for t in track.times])
        np.testing.assert_allclose(got, expected_matrices(track, ops), atol=tol, rtol=0, err_msg=track.name)
        times = sorted(set().union(*(op.GetTimeSamples() for op in xf.GetOrderedXformOps())))
        assert times == track.times.tolist()


@pytest.mark.parametrize("ext", [".usda", ".usdc"])
@pytest.mark.parametrize("precision", ["double", "float"])
@pytest.mark.parametrize("ops", ["trs", "matrix", "euler"])
@pytest.mark.parametrize("layout", ["overlay", "flatten", "delta"])
@pytest.mark.parametrize("name", XFORM_FIXTURES)
def test_written_ops_evaluate_to_the_tracks(tmp_path, name, layout, ops, precision, ext):
    anim = read_usd(fx(name))
    out = write(anim, tmp_path / f"baked{ext}", usd_layout=layout, usd_ops=ops, precision=precision)
    tol = 1e-12 if ops == "matrix" else TOL[precision]
    assert_evaluates_to(composed(out, layout, anim), anim, ops, tol * 10)
    assert validation_errors(out) == []


@pytest.mark.parametrize("layout", ["overlay", "flatten", "delta"])
def test_layouts(tmp_path, layout):
    anim = read_usd(fx("trs.usda"))
    out = write(anim, tmp_path / "baked.usda", usd_layout=layout)
    layer = Sdf.Layer.FindOrOpen(out)
    if layout == "overlay":
        assert list(layer.subLayerPaths) == [os.path.relpath(fx("trs.usda"), str(tmp_path))]
    else:
        assert list(layer.subLayerPaths) == []
    specs = []
    layer.Traverse(Sdf.Path.absoluteRootPath, lambda p: specs.append(layer.GetPrimAtPath(p)) if p.IsPrimPath() else None)
    if layout in ("overlay", "delta"):
        assert specs and all(s.specifier == Sdf.SpecifierOver for s in specs)
        assert {s.path.pathString for s in specs} == {"/World", "/World/Box"}
    if layout in ("overlay", "flatten"):
        stage = Usd.Stage.Open(out)  # the whole scene shows, static prims included
        assert stage.GetPrimAtPath("/World/Ground").IsA(UsdGeom.Cube)
        assert stage.GetPrimAtPath("/World/Box/Geom").IsDefined()
        assert stage.GetDefaultPrim().GetPath() == Sdf.Path("/World")
    if layout == "flatten":
        assert len(Usd.Stage.Open(out).GetUsedLayers()) <= 2  # itself (+ session layer)


def test_overlay_path_is_relative_to_the_final_output(tmp_path):
    anim = read_usd(fx("trs.usda"))
    (tmp_path / "sub").mkdir()
    final = tmp_path / "sub" / "baked.usda"
    tmp = tmp_path / "sub" / ".baked.tmp.usda"
    write_usd(anim, str(tmp), final_path=str(final))
    os.replace(tmp, final)
    assert list(Sdf.Layer.FindOrOpen(str(final)).subLayerPaths) == [os.path.relpath(fx("trs.usda"), str(tmp_path / "sub"))]
    assert Usd.Stage.Open(str(final)).GetPrimAtPath("/World/Ground").IsValid()


def test_fresh_op_order_hides_old_ops_and_avoids_type_clashes(tmp_path):
    anim = read_usd(fx("trs.usda"))
    out = write(anim, tmp_path / "d.usda", precision="double")
    stage = Usd.Stage.Open(out)
    prim = stage.GetPrimAtPath("/World/Box")
    # the source's orient is quatf and scale float3: double ops get a suffix
    assert list(prim.GetAttribute("xformOpOrder").Get()) == [
        "xformOp:translate", "xformOp:orient:keybake", "xformOp:scale:keybake"]
    out = write(anim, tmp_path / "f.usda", precision="float")
    stage = Usd.Stage.Open(out)
    prim = stage.GetPrimAtPath("/World/Box")
    assert list(prim.GetAttribute("xformOpOrder").Get()) == ["xformOp:translate:keybake", "xformOp:orient", "xformOp:scale"]
    out = write(read_usd(fx("euler.usda")), tmp_path / "m.usda", usd_ops="matrix")
    stage = Usd.Stage.Open(out)
    prim = stage.GetPrimAtPath("/World/Spin")
    assert list(prim.GetAttribute("xformOpOrder").Get()) == ["xformOp:transform"]


def test_euler_ops_write_authored_order_and_multi_turn_angles(tmp_path):
    anim = read_usd(fx("euler.usda"))
    out = write(anim, tmp_path / "e.usda", usd_ops="euler", precision="double")  # "source" keeps float names
    stage = Usd.Stage.Open(out)
    spin = stage.GetPrimAtPath("/World/Spin")
    assert list(spin.GetAttribute("xformOpOrder").Get()) == ["xformOp:translate", "xformOp:rotateZYX", "xformOp:scale"]
    assert spin.GetAttribute("xformOp:rotateZYX").Get(48)[2] == 720.0
    hinge = stage.GetPrimAtPath("/World/Hinge")
    assert "xformOp:rotateY:keybake" in list(hinge.GetAttribute("xformOpOrder").Get())  # source rotateY is float


def test_euler_ops_without_authored_angles_are_unwrapped(tmp_path):
    times = np.arange(9) * 6.0
    q = quat_from_euler(np.stack([np.zeros(9), np.zeros(9), times * 10], axis=1), "XYZ")  # 0..480°
    anim = Animation(tracks=[Track("/Spin", times, rotation=q)])
    out = write(anim, tmp_path / "u.usda", usd_ops="euler")
    stage = Usd.Stage.Open(out)
    z = np.array([stage.GetPrimAtPath("/Spin").GetAttribute("xformOp:rotateXYZ").Get(t)[2] for t in times])
    assert np.all(np.diff(z) > 0) and abs(np.diff(z).max() - 60) < 1e-9


def test_stage_metadata_is_carried(tmp_path):
    anim = read_usd(fx("fps48.usda")).replace(start_time_code=4.0, end_time_code=90.0)
    for layout in ("overlay", "flatten", "delta"):
        out = write(anim, tmp_path / f"{layout}.usdc", usd_layout=layout)
        layer = Sdf.Layer.FindOrOpen(out)
        assert (layer.timeCodesPerSecond, layer.framesPerSecond) == (48, 24)
        assert (layer.startTimeCode, layer.endTimeCode) == (4, 90)
        stage = Usd.Stage.Open(out)
        assert UsdGeom.GetStageUpAxis(stage) == "Y" and UsdGeom.GetStageMetersPerUnit(stage) == 0.01


def test_usdc_output_is_crate_and_usda_is_text(tmp_path):
    anim = read_usd(fx("trs.usda"))
    assert open(write(anim, tmp_path / "a.usdc"), "rb").read(8) == b"PXR-USDC"
    assert open(write(anim, tmp_path / "a.usd"), "rb").read(8) == b"PXR-USDC"
    assert open(write(anim, tmp_path / "a.usda"), "rb").read(9) == b"#usda 1.0"


@pytest.mark.parametrize("layout", ["overlay", "flatten", "delta"])
@pytest.mark.parametrize("ext", [".usda", ".usdc"])
def test_skel_animation_round_trip(tmp_path, layout, ext):
    anim = read_usd(fx("skel.usda"))
    out = write(anim, tmp_path / f"s{ext}", usd_layout=layout)
    assert validation_errors(out) == []
    stage = composed(out, layout, anim)
    skel = UsdSkel.Animation(stage.GetPrimAtPath("/World/Character/Skel/Walk"))
    assert list(skel.GetJointsAttr().Get()) == [t.joint for t in anim.tracks]
    for j, track in enumerate(anim.tracks):
        for i, t in enumerate(track.times):
            q = skel.GetRotationsAttr().Get(t)[j]
            np.testing.assert_allclose([q.GetReal(), *q.GetImaginary()], track.rotation[i], atol=1e-7)
            np.testing.assert_allclose(list(skel.GetTranslationsAttr().Get(t)[j]), track.translation[i], atol=1e-7)
            np.testing.assert_allclose(list(skel.GetScalesAttr().Get(t)[j]), track.scale[i], atol=1e-3)  # half
    if layout != "delta":
        again = read_usd(out)
        for a, b in zip(anim.tracks, again.tracks):
            assert (a.label, a.times.tolist()) == (b.label, b.times.tolist())
            np.testing.assert_allclose(b.rotation, a.rotation, atol=1e-7)


def test_json_sourced_animation_defines_prims(tmp_path):
    times = 48 + np.arange(5) * 0.4  # 24 -> 60 fps style sample times
    tracks = [Track("/Rig/Arm", times, translation=np.outer(times, [1, 0, 0])),
              Track("/Rig/Arm/Hand", times, rotation=quat_from_euler([[0, 0, 30]], "XYZ")),
              Track("/Rig/Walk", times, joint="Hip"), Track("/Rig/Walk", times, joint="Hip/Knee")]
    anim = Animation(tracks=tracks, metadata={"upAxis": "Z"})
    for layout in ("overlay", "flatten"):
        out = write(anim, tmp_path / f"{layout}.usda", usd_layout=layout)
        stage = Usd.Stage.Open(out)
        assert stage.GetPrimAtPath("/Rig").IsA(UsdGeom.Xform)
        assert stage.GetPrimAtPath("/Rig/Arm/Hand").IsA(UsdGeom.Xform)
        assert stage.GetPrimAtPath("/Rig/Walk").IsA(UsdSkel.Animation)
        assert stage.GetDefaultPrim().GetName() == "Rig"
        assert_evaluates_to(stage, anim, "trs", 1e-12)
        assert validation_errors(out) == []
        attr = stage.GetPrimAtPath("/Rig/Arm").GetAttribute("xformOp:translate")
        assert attr.GetTimeSamples() == times.tolist()  # sample times survive the text exactly


def test_double_round_trip_is_exact(tmp_path):
    anim = read_usd(fx("matrix.usda"))
    again = read_usd(write(anim, tmp_path / "x.usdc", usd_layout="flatten"))
    for a, b in zip(anim.tracks, again.tracks):
        np.testing.assert_allclose(b.translation, a.translation, atol=1e-14)
        np.testing.assert_allclose(b.scale, a.scale, atol=1e-12)


def test_reset_xform_stack_is_kept(tmp_path):
    path = str(tmp_path / "src.usda")
    stage = Usd.Stage.CreateNew(path)
    UsdGeom.Xform.Define(stage, "/P").AddTranslateOp().Set((5, 0, 0))
    child = UsdGeom.Xform.Define(stage, "/P/C")
    child.SetResetXformStack(True)
    op = child.AddTranslateOp()
    op.Set((1, 0, 0), 0)
    op.Set((2, 0, 0), 1)
    stage.Save()
    out = write(read_usd(path), tmp_path / "o.usda")
    stage = Usd.Stage.Open(out)
    child = UsdGeom.Xformable(stage.GetPrimAtPath("/P/C"))
    assert child.GetResetXformStack()
    assert np.array(child.ComputeLocalToWorldTransform(1))[3, 0] == 2


def test_bad_requests_are_errors(tmp_path):
    anim = read_usd(fx("trs.usda"))
    with pytest.raises(KeybakeError, match="read-only"):
        write(anim, tmp_path / "x.usdz")
    with pytest.raises(KeybakeError, match="expected one of overlay, flatten, delta, got 'bogus'") as e:
        write(anim, tmp_path / "x.usda", usd_layout="bogus")
    assert e.value.param == "usd_layout"
    with pytest.raises(KeybakeError, match="prim path"):
        write(Animation(tracks=[Track("not a path", [0])]), tmp_path / "y.usda")
    bad = Animation(tracks=[Track("/A", [0, 1], joint="j1"), Track("/A", [0, 2], joint="j2")])
    with pytest.raises(KeybakeError, match="share key times"):
        write(bad, tmp_path / "z.usda")
