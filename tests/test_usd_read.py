"""USD reading, with OpenUSD itself as the oracle."""
from __future__ import annotations

import os
import shutil
import warnings

import numpy as np
import pytest
from pxr import Gf, Sdf, Usd, UsdGeom, UsdSkel

from keybake.errors import KeybakeError, KeybakeWarning
from keybake.formats.usd.read import read_usd
from keybake.matrix import matrix_from_trs

FIXTURES = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "fixtures", "usd")
ALL = sorted(f for f in os.listdir(FIXTURES) if f.endswith(".usda"))


def fx(name):
    return os.path.join(FIXTURES, name)


def usd_local(stage, path, times):
    """USD's own local matrices at ``times``, as column-vector (n, 4, 4)."""
    xf = UsdGeom.Xformable(stage.GetPrimAtPath(path))
    return np.array([np.array(xf.GetLocalTransformation(Usd.TimeCode(t))).T for t in times])


def track_matrices(track):
    return matrix_from_trs(track.translation, track.rotation, track.scale)


@pytest.mark.parametrize("name", ALL)
def test_keys_reproduce_usd_local_transformation(name):
    anim = read_usd(fx(name))
    stage = Usd.Stage.Open(fx(name))
    xform_tracks = [t for t in anim.tracks if t.joint is None]
    for track in xform_tracks:
        expect = usd_local(stage, track.name, track.times)
        np.testing.assert_allclose(track_matrices(track), expect, atol=1e-12, err_msg=track.name)
        xf = UsdGeom.Xformable(stage.GetPrimAtPath(track.name))
        union = sorted(set().union(*(op.GetTimeSamples() for op in xf.GetOrderedXformOps())))
        assert track.times.tolist() == union


def test_trs_fixture_tracks_and_metadata():
    anim = read_usd(fx("trs.usda"))
    assert [t.name for t in anim.tracks] == ["/World/Box"]  # Ground and Geom are static
    assert anim.time_codes_per_second == 24 and anim.frames_per_second == 24
    assert (anim.start_time_code, anim.end_time_code) == (0, 48)
    assert anim.metadata == {"upAxis": "Z", "metersPerUnit": 0.01}
    assert anim.source_path == os.path.abspath(fx("trs.usda"))
    # a lone orient op keeps its authored signs (inspect reports the flipped key)
    track = anim.tracks[0]
    stage = Usd.Stage.Open(fx("trs.usda"))
    orient = UsdGeom.Xformable(stage.GetPrimAtPath("/World/Box")).GetOrderedXformOps()[1]
    authored = np.array([[q.GetReal(), *q.GetImaginary()] for q in map(orient.Get, track.times.tolist())])
    np.testing.assert_allclose(track.rotation, authored, atol=1e-6)
    assert np.any(np.sum(authored[1:] * authored[:-1], axis=1) < 0)  # the fixture does flip a sign


def test_layer_offset_and_scale_map_keys_to_stage_time():
    anim = read_usd(fx("offset.usda"))
    sub = Sdf.Layer.FindOrOpen(fx("offset_sub.usda"))
    authored = set(sub.ListTimeSamplesForPath("/World/Box.xformOp:translate"))
    authored |= set(sub.ListTimeSamplesForPath("/World/Box.xformOp:orient"))
    np.testing.assert_array_equal(anim.tracks[0].times, 10 + 2 * np.array(sorted(authored)))
    stage = Usd.Stage.Open(fx("offset.usda"))
    np.testing.assert_allclose(track_matrices(anim.tracks[0]), usd_local(stage, "/World/Box", anim.tracks[0].times),
                               atol=1e-12)


def test_fps_differs_from_time_codes_per_second():
    anim = read_usd(fx("fps48.usda"))
    assert (anim.time_codes_per_second, anim.frames_per_second) == (48, 24)
    assert (anim.start_time_code, anim.end_time_code) == (0, 96)


def test_unauthored_start_end_are_none(tmp_path):
    path = str(tmp_path / "bare.usda")
    stage = Usd.Stage.CreateNew(path)
    UsdGeom.Xform.Define(stage, "/A").AddTranslateOp().Set(Gf.Vec3d(1, 2, 3), 5)
    stage.Save()
    anim = read_usd(path)
    assert anim.start_time_code is None and anim.end_time_code is None
    assert anim.metadata == {}
    assert anim.tracks[0].times.tolist() == [5.0]


def test_euler_tracks_keep_authored_angles_and_order():
    anim = read_usd(fx("euler.usda"))
    stage = Usd.Stage.Open(fx("euler.usda"))
    by = {t.name: t for t in anim.tracks}
    for name, order, attr in (("/World/Gimbal", "XYZ", "xformOp:rotateXYZ"), ("/World/Spin", "ZYX", "xformOp:rotateZYX")):
        track = by[name]
        assert track.euler_order == order and track.source == f"usd:{attr}"
        a = stage.GetPrimAtPath(name).GetAttribute(attr)
        np.testing.assert_array_equal(track.euler, [list(a.Get(t)) for t in track.times])
    assert by["/World/Spin"].euler[-1, 2] == 720.0  # two full turns survive
    hinge = by["/World/Hinge"]
    assert hinge.euler_order == "Y"
    a = stage.GetPrimAtPath("/World/Hinge").GetAttribute("xformOp:rotateY")
    np.testing.assert_array_equal(hinge.euler[:, 1], [a.Get(t) for t in hinge.times])
    assert not np.any(hinge.euler[:, [0, 2]])


def test_pivot_hinge_keeps_rotate_op_and_pivot_translation():
    anim = read_usd(fx("pivot.usda"))
    track = anim.tracks[0]
    assert track.euler_order == "Y"
    # translate(2) · pivot(1) · R · pivot⁻¹: origin orbits the pivot at x = 3
    stage = Usd.Stage.Open(fx("pivot.usda"))
    np.testing.assert_allclose(track_matrices(track), usd_local(stage, "/World/Door", track.times), atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(track.translation - [3, 0, 0], axis=1), 1.0, atol=1e-12)


def test_nested_prims_have_parent():
    anim = read_usd(fx("nested.usda"))
    by = {t.name: t for t in anim.tracks}
    assert by["/World/Arm"].parent is None
    assert by["/World/Arm/Hand"].parent == "/World/Arm"


def test_matrix_op_is_decomposed_without_euler():
    track = read_usd(fx("matrix.usda")).tracks[0]
    assert track.euler is None and track.source == "usd:xformOp:transform"
    np.testing.assert_allclose(track.scale[1], [2, 2, 2], atol=1e-12)


def test_skel_animation_joints_match_usdskel():
    anim = read_usd(fx("skel.usda"))
    stage = Usd.Stage.Open(fx("skel.usda"))
    skel = UsdSkel.Animation(stage.GetPrimAtPath("/World/Character/Skel/Walk"))
    joints = list(skel.GetJointsAttr().Get())
    assert [t.joint for t in anim.tracks] == joints
    assert {t.name for t in anim.tracks} == {"/World/Character/Skel/Walk"}
    for j, track in enumerate(anim.tracks):
        for i, t in enumerate(track.times):
            tr = skel.GetTranslationsAttr().Get(t)[j]
            q = skel.GetRotationsAttr().Get(t)[j]
            s = skel.GetScalesAttr().Get(t)[j]
            np.testing.assert_allclose(track.translation[i], list(tr), atol=1e-7)
            np.testing.assert_allclose(track.rotation[i], [q.GetReal(), *q.GetImaginary()], atol=1e-7)
            np.testing.assert_allclose(track.scale[i], list(s), atol=1e-7)


def test_select_filters_by_prim_path():
    anim = read_usd(fx("euler.usda"), select=["/World/S*", "/World/Hinge"])
    assert [t.name for t in anim.tracks] == ["/World/Spin", "/World/Hinge"]
    assert read_usd(fx("skel.usda"), select=["/World/Nothing"]).tracks == ()


def test_reset_xform_stack_and_usdc_input(tmp_path):
    path = str(tmp_path / "reset.usdc")
    stage = Usd.Stage.CreateNew(path)
    parent = UsdGeom.Xform.Define(stage, "/P")
    parent.AddTranslateOp().Set(Gf.Vec3d(5, 0, 0), 0)
    child = UsdGeom.Xform.Define(stage, "/P/C")
    child.SetResetXformStack(True)
    op = child.AddTranslateOp()
    op.Set(Gf.Vec3d(1, 0, 0), 0)
    op.Set(Gf.Vec3d(2, 0, 0), 10)
    stage.Save()
    track = read_usd(path).track("/P/C")
    np.testing.assert_allclose(track.translation, [[1, 0, 0], [2, 0, 0]])


def _transform_stage(tmp_path, matrices):
    path = str(tmp_path / "m.usda")
    stage = Usd.Stage.CreateNew(path)
    op = UsdGeom.Xform.Define(stage, "/World/M").AddTransformOp()
    for t, m in matrices:
        op.Set(m, t)
    stage.Save()
    return path


def test_shear_is_dropped_with_a_warning_naming_prim_and_time(tmp_path):
    sheared = Gf.Matrix4d(1, 0, 0, 0, 0.5, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1)
    path = _transform_stage(tmp_path, [(0, Gf.Matrix4d(1)), (7, sheared)])
    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        read_usd(path)
    msgs = [str(w.message) for w in rec if issubclass(w.category, KeybakeWarning)]
    assert any("shear" in m and "/World/M t=7" in m and path in m for m in msgs), msgs


def test_singular_key_is_an_error_naming_prim_and_time(tmp_path):
    flat = Gf.Matrix4d(1).SetScale(Gf.Vec3d(1, 0, 1))
    path = _transform_stage(tmp_path, [(0, Gf.Matrix4d(1)), (3, flat)])
    with pytest.raises(KeybakeError) as err:
        read_usd(path)
    assert err.value.file == path and err.value.location() == "/World/M t=3"


def test_negative_determinant_becomes_negative_scale(tmp_path):
    mirror = Gf.Matrix4d(1).SetScale(Gf.Vec3d(-1, 1, 1))
    path = _transform_stage(tmp_path, [(0, mirror), (5, mirror * Gf.Matrix4d(1).SetRotate(Gf.Rotation(Gf.Vec3d(0, 0, 1), 30)))])
    track = read_usd(path).tracks[0]
    assert np.all(np.prod(track.scale, axis=1) < 0)
    stage = Usd.Stage.Open(path)
    np.testing.assert_allclose(track_matrices(track), usd_local(stage, "/World/M", track.times), atol=1e-12)


def test_skel_array_length_mismatch_is_an_error(tmp_path):
    path = str(tmp_path / "bad_skel.usda")
    stage = Usd.Stage.CreateNew(path)
    anim = UsdSkel.Animation.Define(stage, "/Anim")
    anim.CreateJointsAttr(["a", "b"])
    anim.CreateTranslationsAttr().Set([Gf.Vec3f(0, 0, 0)], 4)
    stage.Save()
    with pytest.raises(KeybakeError) as err:
        read_usd(path)
    assert err.value.file == path and err.value.location() == "/Anim: translations t=4"
    assert "expected 2" in err.value.what


def test_garbage_usda_is_an_error_with_the_file(tmp_path):
    path = str(tmp_path / "garbage.usda")
    with open(path, "w") as f:
        f.write("#usda 1.0\ndef Xform \"A\" { double3 xformOp:translate = (1, 2 }\n")
    with pytest.raises(KeybakeError) as err:
        read_usd(path)
    assert err.value.file == path and "pxrInternal" not in str(err.value)
    assert path in str(err.value)


def test_truncated_usdc_is_an_error_with_the_file(tmp_path):
    full = str(tmp_path / "full.usdc")
    Sdf.Layer.FindOrOpen(fx("trs.usda")).Export(full)
    data = open(full, "rb").read()
    path = str(tmp_path / "cut.usdc")
    with open(path, "wb") as f:
        f.write(data[: len(data) // 2])
    with pytest.raises(KeybakeError) as err:
        read_usd(path)
    assert err.value.file == path


def test_missing_sublayer_is_an_error_with_the_file(tmp_path):
    path = str(tmp_path / "orphan.usda")
    shutil.copy(fx("offset.usda"), path)  # offset_sub.usda is not beside it
    with pytest.raises(KeybakeError) as err:
        read_usd(path)
    assert err.value.file == path and "sublayer" in err.value.what and "offset_sub.usda" in err.value.what


def test_label_replaces_path_in_errors(tmp_path):
    path = str(tmp_path / "stdin.usda")
    with open(path, "w") as f:
        f.write("not usd at all")
    with pytest.raises(KeybakeError) as err:
        read_usd(path, label="-")
    assert err.value.file == "-"
