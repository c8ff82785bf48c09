"""USD skinning bakes against OpenUSD: ``UsdSkel.BakeSkinning`` on a copy of the stage is the oracle.

Fixtures: OpenUSD's own BakeSkinning test assets (lbs.usda, dqs.usda,
fixtures/usd/skin/README.md) and keybake's tube.usda
(make_skin_fixtures.py: animated ancestors, joint remapping, a joint the
animation leaves out, joint scale, rigid binding, per-prim skinningMethod).

Points are compared in world space (``points · localToWorld``): BakeSkinning
bakes a rigidly bound prim as a transform, keybake as points; the world
positions are what both promise.  Tolerance: 1e-5 of the mesh's size.
"""
from __future__ import annotations

import os
import shutil
import warnings

import numpy as np
import pytest
from pxr import Usd, UsdGeom, UsdSkel

from keybake.errors import KeybakeError
from keybake.skin.bake import bake_skinning
from keybake.skin.write import write_skin_overlay

SKIN = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "fixtures", "usd", "skin")
REL_TOL = 1e-5


def fixture(name):
    return os.path.join(SKIN, name)


def usd_baked(src, tmp_path, skinning_method=None):
    """A copy of ``src`` baked by UsdSkel.BakeSkinning (optionally forcing every prim's skinningMethod)."""
    copy = str(tmp_path / ("oracle_" + os.path.basename(src)))
    shutil.copy(src, copy)
    stage = Usd.Stage.Open(copy)
    if skinning_method:
        for prim in stage.Traverse():
            if prim.HasAPI(UsdSkel.BindingAPI):
                UsdSkel.BindingAPI(prim).CreateSkinningMethodAttr().Set(skinning_method)
    assert UsdSkel.BakeSkinning(stage.Traverse())
    return stage


def world_points(stage, path, times):
    """(S, V, 3) world positions of a prim's points at ``times``, composed by OpenUSD."""
    prim = stage.GetPrimAtPath(path)
    attr = UsdGeom.PointBased(prim).GetPointsAttr()
    out = []
    for t in times:
        m = np.array(UsdGeom.XformCache(Usd.TimeCode(t)).GetLocalToWorldTransform(prim))
        out.append(np.array(attr.Get(Usd.TimeCode(t)), dtype=np.float64) @ m[:3, :3] + m[3, :3])
    return np.array(out)


def authored_times(src):
    stage = Usd.Stage.Open(src)
    times = set()
    for prim in stage.Traverse():
        if prim.IsA(UsdSkel.Animation) or prim.IsA(UsdGeom.Xformable):
            for attr in prim.GetAttributes():
                times.update(attr.GetTimeSamples())
    return np.array(sorted(times))


def overlay(src, tmp_path, **options):
    """keybake's bake written as an overlay, reopened by OpenUSD; returns (stage, bake)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # non-point-based prims and normals are reported, checked below
        bake = bake_skinning(src, **options)
    out = str(tmp_path / "skinned.usda")
    write_skin_overlay(bake, out)
    return Usd.Stage.Open(out), bake


def assert_close_to_oracle(ours, oracle, paths, times):
    for path in paths:
        expected = world_points(oracle, path, times)
        got = world_points(ours, path, times)
        size = np.ptp(expected.reshape(-1, 3), axis=0).max()
        err = np.abs(got - expected).max() / size
        assert err < REL_TOL, f"{path}: {err:.3g} of the mesh size"


@pytest.mark.parametrize("name", ["lbs.usda", "dqs.usda", "tube.usda"])
@pytest.mark.parametrize("method", ["source", "slerp", "screw"])
def test_source_skinning_at_authored_times_equals_bakeskinning(tmp_path, name, method):
    """At the authored times every method gives the keys, so every one must equal UsdSkel's bake."""
    src = fixture(name)
    times = authored_times(src)
    ours, bake = overlay(src, tmp_path, method=method, skinning="source", times=times)
    np.testing.assert_array_equal(bake.times, times)
    assert_close_to_oracle(ours, usd_baked(src, tmp_path), bake.points, times)


@pytest.mark.parametrize("skinning, token", [("lbs", "classicLinear"), ("dqs", "dualQuaternion")])
def test_skinning_option_overrides_the_prims_method(tmp_path, skinning, token):
    src = fixture("tube.usda")
    times = authored_times(src)
    ours, bake = overlay(src, tmp_path, method="source", skinning=skinning, times=times)
    assert set(bake.skinning.values()) == {skinning}
    assert_close_to_oracle(ours, usd_baked(src, tmp_path, skinning_method=token), bake.points, times)


@pytest.mark.parametrize("name", ["lbs.usda", "dqs.usda"])
def test_slerp_between_keys_equals_usdskels_own_interpolation(tmp_path, name):
    """UsdSkel plays a SkelAnimation by slerp (rotations) and lerp: keybake's slerp at 96 fps must agree.

    (These assets keep their half-precision scales constant; UsdSkel rounds
    interpolated half scales to half, which keybake does not.)
    """
    src = fixture(name)
    ours, bake = overlay(src, tmp_path, method="slerp", skinning="source", fps=96)
    assert len(bake.times) == 117 and not np.all(np.mod(bake.times, 1) == 0)
    stage = Usd.Stage.Open(src)
    cache = UsdSkel.Cache()
    root = UsdSkel.Root(stage.GetPrimAtPath("/Root"))
    cache.Populate(root, Usd.PrimDefaultPredicate)
    (binding,) = cache.ComputeSkelBindings(root, Usd.PrimDefaultPredicate)
    skel_query = cache.GetSkelQuery(binding.GetSkeleton())
    for target in binding.GetSkinningTargets():
        path = str(target.GetPrim().GetPath())
        if path not in bake.points:
            continue
        rest = UsdGeom.PointBased(target.GetPrim()).GetPointsAttr().Get()
        for i, t in enumerate(bake.times[::7]):
            xforms = skel_query.ComputeSkinningTransforms(Usd.TimeCode(t))
            pts = rest.__class__(rest)
            assert target.ComputeSkinnedPoints(xforms, pts, Usd.TimeCode(t))
            expected = np.array(pts, dtype=np.float64)  # skel space = gprim space in these assets
            got = np.array(UsdGeom.PointBased(ours.GetPrimAtPath(path)).GetPointsAttr().Get(t))
            assert np.abs(got - expected).max() < REL_TOL * np.ptp(expected, axis=0).max(), (path, t)


@pytest.mark.parametrize("method", ["screw", "slerp"])
@pytest.mark.parametrize("name, path, rigid_joints", [
    ("dqs.usda", "/Root/Mesh", (0, 1, 2)),
    ("tube.usda", "/World/Char/Tube", (1,)),  # "root" (its other joints scale)
    ("tube.usda", "/World/Char/Box", (0,)),   # rigidly bound to "root/side"
])
def test_between_keys_rigid_parts_stay_rigid_under_dqs(tmp_path, method, name, path, rigid_joints):
    """Vertices bound wholly to one unscaled joint keep their mutual distances at every sample."""
    src = fixture(name)
    _, bake = overlay(src, tmp_path, method=method, skinning="dqs", fps=72)
    stage = Usd.Stage.Open(src)
    query = UsdSkel.BindingAPI(stage.GetPrimAtPath(path))
    n = len(bake.points[path][0])
    w = np.array(query.GetJointWeightsPrimvar().Get())
    idx = np.array(query.GetJointIndicesPrimvar().Get())
    w, idx = (np.broadcast_to(w, (n, w.size)), np.broadcast_to(idx, (n, idx.size))) if w.size < n else \
        (w.reshape(n, -1), idx.reshape(n, -1))
    baked = bake.points[path]  # gprim space: distances there are world distances up to a constant scale
    checked = 0
    for k in rigid_joints:
        group = np.any((w == 1) & (idx == k), axis=1)
        if group.sum() < 2:
            continue
        d0 = np.linalg.norm(baked[0][group][:, None] - baked[0][group][None], axis=-1)
        d = np.linalg.norm(baked[:, group][:, :, None] - baked[:, group][:, None], axis=-1)
        np.testing.assert_allclose(d, np.broadcast_to(d0, d.shape), atol=1e-5 * d0.max())
        checked += 1
    assert checked and len(bake.times) > 24


def test_overlay_switches_usdskel_off_and_keeps_the_input(tmp_path):
    src = fixture("dqs.usda")
    before = open(src, "rb").read()
    ours, bake = overlay(src, tmp_path, method="slerp", fps=24)
    assert open(src, "rb").read() == before
    assert ours.GetPrimAtPath("/Root").GetTypeName() == "Xform"  # no second skinning of baked points
    assert not ours.GetPrimAtPath("/Root").GetAttribute("extentsHint").Get(5)
    layer = ours.GetRootLayer()
    assert [os.path.realpath(os.path.join(str(tmp_path), p)) for p in layer.subLayerPaths] == [os.path.realpath(src)]
    mesh = UsdGeom.Mesh(ours.GetPrimAtPath("/Root/Mesh"))
    pts = np.array(mesh.GetPointsAttr().Get(12))
    np.testing.assert_allclose(np.array(mesh.GetExtentAttr().Get(12)), [pts.min(0), pts.max(0)], rtol=1e-6)


def test_usdc_output_holds_the_same_points(tmp_path):
    src = fixture("tube.usda")
    bake = bake_skinning(src, method="screw", fps=48)
    write_skin_overlay(bake, str(tmp_path / "out.usdc"))
    stage = Usd.Stage.Open(str(tmp_path / "out.usdc"))
    got = np.array(UsdGeom.Mesh(stage.GetPrimAtPath("/World/Char/Tube")).GetPointsAttr().Get(bake.times[5]))
    np.testing.assert_allclose(got, bake.points["/World/Char/Tube"][5], rtol=1e-6, atol=1e-6)


@pytest.mark.parametrize("name", ["lbs.usda", "dqs.usda"])
@pytest.mark.parametrize("method", ["source", "screw"])
def test_rigid_prims_that_are_not_point_based_get_bakeskinnings_transform(tmp_path, name, method):
    """A skinned Sphere / Cube / Cylinder (constant influences; the Cube blends two joints) is baked as a transform."""
    src = fixture(name)
    times = authored_times(src)
    ours, bake = overlay(src, tmp_path, method=method, times=times)
    oracle = usd_baked(src, tmp_path)
    assert set(bake.transforms) == {"/Root/Sphere", "/Root/Cube", "/Root/Cylinder"}
    for path in bake.transforms:
        assert ours.GetPrimAtPath(path).GetAttribute("xformOp:transform").GetTimeSamples() == list(times)
        for t in times:
            expected = np.array(UsdGeom.XformCache(t).GetLocalToWorldTransform(oracle.GetPrimAtPath(path)))
            got = np.array(UsdGeom.XformCache(t).GetLocalToWorldTransform(ours.GetPrimAtPath(path)))
            np.testing.assert_allclose(got, expected, atol=1e-6, err_msg=(path, t))


def test_a_stage_without_skinning_is_refused():
    with pytest.raises(KeybakeError, match="expected a SkelRoot binding a Skeleton"):
        bake_skinning(os.path.join(SKIN, "..", "nested.usda"))


def test_unknown_skinning_is_named():
    with pytest.raises(KeybakeError) as err:
        bake_skinning(fixture("lbs.usda"), skinning="cubic")
    assert err.value.param == "skinning"


@pytest.mark.parametrize("name, paths", [
    ("lbs.usda", {"/Root/MeshWithNormals", "/Root/MeshWithFaceVaryingNormals"}),
    ("dqs.usda", {"/Root/MeshWithNormals", "/Root/MeshWithFaceVaryingNormals"}),
])
@pytest.mark.parametrize("method", ["source", "slerp"])
def test_vertex_and_face_varying_normals_equal_bakeskinnings(tmp_path, name, paths, method):
    src = fixture(name)
    times = authored_times(src)
    ours, bake = overlay(src, tmp_path, method=method, times=times)
    oracle = usd_baked(src, tmp_path)
    assert_normals_equal(ours, oracle, bake, paths, times)


@pytest.mark.parametrize("skinning, token", [("lbs", "classicLinear"), ("dqs", "dualQuaternion")])
def test_normals_under_non_uniform_joint_scale(tmp_path, skinning, token):
    """tube.usda's mid joint scales (1.4, 0.8, 1) at t=12: normals move by the inverse transposes.

    LBS equals UsdSkel at every key.  DQS too, except at the stretched key:
    there UsdSkel takes the rotation of each inverse-transposed matrix by
    Gram-Schmidt (``GetOrthonormalized``) while keybake takes the polar
    rotation (the rotation its points use), so they differ by a few
    thousandths there — and agree at every other key.
    """
    src = fixture("tube.usda")
    times = authored_times(src)
    ours, bake = overlay(src, tmp_path, method="source", skinning=skinning, times=times)
    oracle = usd_baked(src, tmp_path, skinning_method=token)
    exact = times if skinning == "lbs" else times[times != 12]
    assert_normals_equal(ours, oracle, bake, {"/World/Char/Tube"}, exact)
    if skinning == "dqs":
        assert_normals_equal(ours, oracle, bake, {"/World/Char/Tube"}, [12.0], atol=1e-2)


def assert_normals_equal(ours, oracle, bake, paths, times, atol=1e-5):
    assert set(bake.normals) == paths
    for path in bake.normals:
        expected = UsdGeom.PointBased(oracle.GetPrimAtPath(path)).GetNormalsAttr()
        got = UsdGeom.PointBased(ours.GetPrimAtPath(path)).GetNormalsAttr()
        assert set(times) <= set(got.GetTimeSamples())
        for t in times:
            np.testing.assert_allclose(np.array(got.Get(t)), np.array(expected.Get(t)), atol=atol, err_msg=(path, t))


def test_progress_reports_every_pair_once_and_ends_complete():
    calls = []
    bake = bake_skinning(fixture("tube.usda"), method="slerp", fps=48, progress=lambda d, t: calls.append((d, t)))
    total = len(bake.times) * (sum(p.shape[1] for p in bake.points.values()) + 4 * len(bake.transforms))
    assert calls[-1] == (total, total)
    assert [d for d, _ in calls] == sorted(d for d, _ in calls)


def _skel_from_world(stage, skeleton, times, world):
    """(S, V, 3) world points moved into the Skeleton prim's space: skelLocalToWorld⁻¹ at each time."""
    out = []
    for t, pts in zip(times, world):
        m = np.linalg.inv(np.array(UsdGeom.XformCache(Usd.TimeCode(t)).GetLocalToWorldTransform(
            stage.GetPrimAtPath(skeleton))))
        out.append(pts @ m[:3, :3] + m[3, :3])  # GfMatrix4d is row-vector
    return np.array(out)


@pytest.mark.parametrize("name, skeleton", [("tube.usda", "/World/Char/Skel"), ("lbs.usda", "/Root/Skel")])
@pytest.mark.parametrize("space", ["skel", "world"])
def test_skel_and_world_space_are_bakeskinnings_points_moved_by_the_skeletons_transform(tmp_path, name, skeleton,
                                                                                      space):
    src = fixture(name)
    times = authored_times(src)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        bake = bake_skinning(src, method="source", times=times, space=space)
    assert bake.space == space
    oracle = usd_baked(src, tmp_path)
    for path in bake.points:
        expected = world_points(oracle, path, times)
        if space == "skel":
            expected = _skel_from_world(oracle, skeleton, times, expected)
        err = np.abs(bake.points[path] - expected).max() / np.ptp(expected.reshape(-1, 3), axis=0).max()
        assert err < REL_TOL, f"{path}: {err:.3g} of the mesh size"


def test_skel_space_differs_from_world_where_the_skeleton_moves():
    src = fixture("tube.usda")
    skel = bake_skinning(src, method="slerp", fps=6, space="skel").points["/World/Char/Tube"]
    world = bake_skinning(src, method="slerp", fps=6, space="world").points["/World/Char/Tube"]
    assert np.abs(skel - world).max() > 0.5  # /World moves and turns, Char scales by 2, Skel is offset


def test_an_overlay_needs_prim_space(tmp_path):
    bake = bake_skinning(fixture("tube.usda"), method="slerp", fps=6, space="skel")
    with pytest.raises(KeybakeError, match="expected points in each prim's own space for a USD overlay"):
        write_skin_overlay(bake, str(tmp_path / "x.usda"))
    assert not os.path.exists(tmp_path / "x.usda")


@pytest.mark.parametrize("method", ["source", "slerp"])
@pytest.mark.parametrize("skinning", ["source", "dqs"])
def test_blend_shapes_are_applied_before_skinning_as_bakeskinning_does(tmp_path, method, skinning):
    """Dense and sparse shapes, an inbetween, weights outside [0, 1], the prim's own shape order (fixture)."""
    src = fixture("blendshapes.usda")
    times = np.arange(21.0)  # BakeSkinning bakes every frame; the weights are keyed at 0, 5, 15, 20
    ours, bake = overlay(src, tmp_path, method=method, skinning=skinning, times=times)
    token = {"source": None, "dqs": "dualQuaternion"}[skinning]
    oracle = usd_baked(src, tmp_path, token)
    assert_close_to_oracle(ours, oracle, ["/Root/Face", "/Root/Plain"], times)
    assert_normals_equal(ours, oracle, bake, {"/Root/Face", "/Root/Plain"}, times)  # with normalOffsets
    face, plain = bake.points["/Root/Face"], bake.points["/Root/Plain"]
    assert np.abs(face - plain).max() > 0.2  # the same skinning without shapes: they matter
    assert np.abs(bake.normals["/Root/Face"] - bake.normals["/Root/Plain"]).max() > 0.2


def test_blend_shape_weight_keys_are_keys_of_the_bake():
    bake = bake_skinning(fixture("blendshapes.usda"), method="slerp", fps=12, keep_keys=True)
    assert {5.0, 15.0} <= set(bake.times.tolist())  # weight keys; the joints are keyed at 0, 10, 20 only
