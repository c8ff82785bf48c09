"""Sparse USD writing: a constant channel is written once; no identity op the source lacks (issue 12 item 3).

OpenUSD is the oracle: the composed sparse output must evaluate, at every
bake time, exactly as the dense output does (``GetLocalTransformation``,
``UsdSkel.AnimQuery``), while holding a default value where dense holds a
sample per frame; and a stronger layer's default overriding weaker time
samples is checked on usd-core itself.
"""
from __future__ import annotations

import os

import numpy as np
import pytest
from pxr import Sdf, Usd, UsdGeom, UsdSkel

import keybake
from keybake.formats.usd.read import read_usd
from keybake.model import Animation, Track

FIXTURES = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "fixtures", "usd")

SOURCE = """#usda 1.0
(
    defaultPrim = "World"
    endTimeCode = 24
    startTimeCode = 0
    timeCodesPerSecond = 24
)
def Xform "World"
{
    def Xform "Moves"
    {
        double3 xformOp:translate.timeSamples = { 0: (0, 0, 0), 12: (1, 2, 3), 24: (4, 0, 0) }
        float3 xformOp:scale.timeSamples = { 0: (1, 2, 1), 24: (1, 2, 1) }
        uniform token[] xformOpOrder = ["xformOp:translate", "xformOp:scale"]
    }
    def Xform "Slides"
    {
        double3 xformOp:translate.timeSamples = { 0: (0, 0, 0), 24: (0, 5, 0) }
        uniform token[] xformOpOrder = ["xformOp:translate"]
    }
    def Xform "Still"
    {
        double3 xformOp:translate.timeSamples = { 0: (7, 8, 9), 24: (7, 8, 9) }
        uniform token[] xformOpOrder = ["xformOp:translate"]
    }
}
"""
PRIMS = ["/World/Moves", "/World/Slides", "/World/Still"]


@pytest.fixture
def source(tmp_path):
    path = tmp_path / "src.usda"
    path.write_text(SOURCE)
    return str(path)


def test_usd_core_a_stronger_default_overrides_weaker_time_samples(tmp_path):
    weak = Sdf.Layer.CreateAnonymous(".usda")
    spec = Sdf.PrimSpec(weak, "A", Sdf.SpecifierDef, "Xform")
    attr = Sdf.AttributeSpec(spec, "x", Sdf.ValueTypeNames.Double)
    weak.SetTimeSample(attr.path, 0.0, 1.0)
    weak.SetTimeSample(attr.path, 10.0, 2.0)
    strong = Sdf.Layer.CreateAnonymous(".usda")
    over = Sdf.PrimSpec(strong, "A", Sdf.SpecifierOver)
    Sdf.AttributeSpec(over, "x", Sdf.ValueTypeNames.Double).default = 5.0
    strong.subLayerPaths.append(weak.identifier)
    stage = Usd.Stage.Open(strong)
    a = stage.GetPrimAtPath("/A").GetAttribute("x")
    assert [a.Get(t) for t in (0.0, 5.0, 10.0)] == [5.0, 5.0, 5.0]
    assert a.GetResolveInfo(5.0).GetSource() == Usd.ResolveInfoSourceDefault


def _bake(source, tmp_path, name, **options):
    anim = keybake.resample(read_usd(source), fps=24)
    out = str(tmp_path / name)
    keybake.save(anim, out, **options)
    return anim, out


def _local(stage, prim, times):
    xf = UsdGeom.Xformable(stage.GetPrimAtPath(prim))
    return np.array([np.array(xf.GetLocalTransformation(t)) for t in times])


@pytest.mark.parametrize("ext", [".usda", ".usdc"])
@pytest.mark.parametrize("layout", ["overlay", "flatten", "delta"])
def test_sparse_evaluates_exactly_as_dense(source, tmp_path, layout, ext):
    anim, dense = _bake(source, tmp_path, f"dense{ext}", usd_layout=layout)
    _, sparse = _bake(source, tmp_path, f"sparse{ext}", usd_layout=layout, sparse=True)
    times = anim.tracks[0].times.tolist()
    stages = []
    for out in (dense, sparse):
        if layout == "delta":  # a delta is meant to be layered over its source
            root = Sdf.Layer.CreateAnonymous(".usda")
            root.timeCodesPerSecond = 24
            root.subLayerPaths = [out, source]
            stages.append(Usd.Stage.Open(root))
        else:
            stages.append(Usd.Stage.Open(out))
    for prim in PRIMS:
        np.testing.assert_array_equal(_local(stages[1], prim, times), _local(stages[0], prim, times), err_msg=prim)
    assert os.path.getsize(sparse) < os.path.getsize(dense)


def test_constant_channels_are_defaults_and_no_identity_op_is_added(source, tmp_path):
    anim, out = _bake(source, tmp_path, "s.usda", sparse=True)
    stage = Usd.Stage.Open(out)
    layer = Sdf.Layer.FindOrOpen(out)
    moves = stage.GetPrimAtPath("/World/Moves")
    assert list(moves.GetAttribute("xformOpOrder").Get()) == ["xformOp:translate", "xformOp:scale"]
    scale = layer.GetAttributeAtPath("/World/Moves.xformOp:scale")
    assert tuple(scale.default) == (1, 2, 1) and layer.GetNumTimeSamplesForPath(scale.path) == 0
    assert layer.GetNumTimeSamplesForPath("/World/Moves.xformOp:translate") == len(anim.tracks[0].times)
    # the source has no orient op and the bake's rotation is the identity: none is added
    slides = stage.GetPrimAtPath("/World/Slides")
    assert list(slides.GetAttribute("xformOpOrder").Get()) == ["xformOp:translate"]
    # dense adds them
    _, dense = _bake(source, tmp_path, "d.usda")
    dstage = Usd.Stage.Open(dense)
    assert list(dstage.GetPrimAtPath("/World/Slides").GetAttribute("xformOpOrder").Get()) == [
        "xformOp:translate", "xformOp:orient", "xformOp:scale"]


def test_a_fully_constant_prim_keeps_one_key_and_reads_back(source, tmp_path):
    _, out = _bake(source, tmp_path, "s.usda", sparse=True)
    layer = Sdf.Layer.FindOrOpen(out)
    assert layer.GetNumTimeSamplesForPath("/World/Still.xformOp:translate") == 1
    back = {t.name: t for t in read_usd(out).tracks}
    assert set(back) == set(PRIMS)
    assert back["/World/Still"].key_count == 1
    np.testing.assert_array_equal(back["/World/Still"].translation[0], [7, 8, 9])
    stage = Usd.Stage.Open(out)
    np.testing.assert_array_equal(_local(stage, "/World/Still", [-5.0, 11.5, 100.0])[:, 3, :3], [[7, 8, 9]] * 3)


def test_constant_tol_is_relative_and_defaults_to_1e_12(tmp_path):
    times = np.arange(4.0)
    wobble = np.array([[100, 0, 0], [100 * (1 + 1e-9), 0, 0], [100, 0, 0], [100, 0, 0]])
    grows = np.linspace(1, 2, 4)[:, None] * np.ones(3)
    anim = Animation(tracks=[Track("/A", times, translation=wobble, rotation=[0.6, 0.8, 0, 0], scale=grows)])
    for tol, samples in ((1e-12, 4), (1e-8, 0)):  # 1e-9 relative: a sample each by default, a default at 1e-8
        out = str(tmp_path / f"t{tol}.usda")
        keybake.save(anim, out, sparse=True, constant_tol=tol)
        layer = Sdf.Layer.FindOrOpen(out)
        assert layer.GetNumTimeSamplesForPath("/A.xformOp:translate") == samples
        assert layer.GetNumTimeSamplesForPath("/A.xformOp:orient") == 0
        stage = Usd.Stage.Open(out)
        np.testing.assert_allclose(_local(stage, "/A", times)[:, 3, :3], wobble, rtol=1e-8)
    with pytest.raises(keybake.KeybakeError, match="constant_tol"):
        keybake.save(anim, str(tmp_path / "bad.usda"), sparse=True, constant_tol=float("nan"))


def test_sparse_skel_constant_arrays_are_defaults_and_animquery_agrees(tmp_path):
    src = os.path.join(FIXTURES, "skel.usda")
    anim = keybake.resample(read_usd(src), fps=24)
    dense, sparse = str(tmp_path / "d.usda"), str(tmp_path / "s.usda")
    keybake.save(anim, dense)
    keybake.save(anim, sparse, sparse=True)
    layer = Sdf.Layer.FindOrOpen(sparse)
    path = [t.name for t in anim.tracks][0]
    assert layer.GetNumTimeSamplesForPath(f"{path}.scales") == 0
    assert layer.GetAttributeAtPath(f"{path}.scales").default is not None
    times = anim.tracks[0].times.tolist()
    got = []
    for out in (dense, sparse):
        stage = Usd.Stage.Open(out)
        query = UsdSkel.Cache().GetAnimQuery(UsdSkel.Animation(stage.GetPrimAtPath(path)))
        got.append(np.array([np.array(query.ComputeJointLocalTransforms(t)) for t in times]))
    np.testing.assert_array_equal(got[1], got[0])
    assert os.path.getsize(sparse) < os.path.getsize(dense)
    assert sorted(t.label for t in read_usd(sparse).tracks) == sorted(t.label for t in anim.tracks)


def test_sparse_is_off_by_default(source, tmp_path):
    _, out = _bake(source, tmp_path, "d.usda")
    layer = Sdf.Layer.FindOrOpen(out)
    assert layer.GetAttributeAtPath("/World/Moves.xformOp:scale").default is None


@pytest.mark.parametrize("ops", ["trs", "matrix", "euler"])
def test_an_identity_track_keeps_one_op_and_reads_back(tmp_path, ops):
    anim = Animation(tracks=[Track("/Rest", np.arange(5.0)), Track("/Moves", np.arange(5.0),
                                                                  translation=np.arange(15.0).reshape(5, 3))])
    out = str(tmp_path / "i.usda")
    keybake.save(anim, out, sparse=True, usd_ops=ops)
    stage = Usd.Stage.Open(out)
    assert len(UsdGeom.Xformable(stage.GetPrimAtPath("/Rest")).GetOrderedXformOps()) == 1
    np.testing.assert_array_equal(_local(stage, "/Rest", [0.0, 2.5]), [np.eye(4)] * 2)
    back = {t.name: t for t in read_usd(out).tracks}
    assert set(back) == {"/Rest", "/Moves"} and back["/Rest"].key_count == 1


def test_usd_core_a_stronger_default_overrides_weaker_value_clips(tmp_path):
    clip = Sdf.Layer.CreateNew(str(tmp_path / "clip.usda"))
    spec = Sdf.PrimSpec(clip, "A", Sdf.SpecifierDef, "Xform")
    attr = Sdf.AttributeSpec(spec, "x", Sdf.ValueTypeNames.Double)
    clip.SetTimeSample(attr.path, 0.0, 1.0)
    clip.SetTimeSample(attr.path, 10.0, 9.0)
    clip.Save()
    src = Sdf.Layer.CreateNew(str(tmp_path / "src.usda"))
    Sdf.AttributeSpec(Sdf.PrimSpec(src, "A", Sdf.SpecifierDef, "Xform"), "x", Sdf.ValueTypeNames.Double)
    src.Save()
    stage = Usd.Stage.Open(src)
    clips = Usd.ClipsAPI(stage.GetPrimAtPath("/A"))
    clips.SetClipAssetPaths([Sdf.AssetPath("./clip.usda")])
    clips.SetClipPrimPath("/A")
    clips.SetClipActive([(0, 0)])
    clips.SetClipTimes([(0, 0), (10, 10)])
    clips.SetClipManifestAssetPath(Sdf.AssetPath("./clip.usda"))
    src.Save()
    assert stage.GetPrimAtPath("/A").GetAttribute("x").Get(2.0) == pytest.approx(2.6)
    strong = Sdf.Layer.CreateNew(str(tmp_path / "strong.usda"))
    strong.subLayerPaths.append("./src.usda")
    Sdf.AttributeSpec(Sdf.PrimSpec(strong, "A", Sdf.SpecifierOver), "x", Sdf.ValueTypeNames.Double).default = 5.0
    top = Usd.Stage.Open(strong)
    x = top.GetPrimAtPath("/A").GetAttribute("x")
    assert [x.Get(t) for t in (0.0, 2.0, 10.0)] == [5.0, 5.0, 5.0]
