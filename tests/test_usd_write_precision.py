"""Precision ``source`` (the default) keeps each source op's type and name (issue 9 item 8).

OpenUSD is the oracle: the written ops' types and names are read with
``pxr``, every attribute's spec types agree across the composed layers (no
type conflict), and the composed stage evaluates to the source's own
evaluation at its keys.
"""
from __future__ import annotations

import os

import numpy as np
import pytest
from pxr import Usd, UsdGeom

import keybake
from keybake.formats.usd import FORMAT
from keybake.formats.usd.read import read_usd

FIXTURES = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "fixtures", "usd")
MAYA = ["xformOp:translate", "xformOp:orient", "xformOp:scale"]


def ops_of(path, prim="/World/Box"):
    stage = Usd.Stage.Open(str(path))
    xf = UsdGeom.Xformable(stage.GetPrimAtPath(prim))
    return stage, xf, [(op.GetOpName(), str(op.GetAttr().GetTypeName())) for op in xf.GetOrderedXformOps()]


def assert_no_type_conflict(stage, prim_path):
    for attr in stage.GetPrimAtPath(prim_path).GetAttributes():
        types = {str(spec.typeName) for spec in attr.GetPropertyStack()}
        assert len(types) <= 1, f"{attr.GetName()}: specs typed {types} across layers"


def assert_plays_like(stage, src_path, prim, times, tol):
    src = Usd.Stage.Open(src_path)
    a = UsdGeom.Xformable(stage.GetPrimAtPath(prim))
    b = UsdGeom.Xformable(src.GetPrimAtPath(prim))
    for t in times:
        np.testing.assert_allclose(np.array(a.GetLocalTransformation(t)), np.array(b.GetLocalTransformation(t)),
                                   atol=tol, err_msg=f"t={t}")


def test_source_is_the_declared_default():
    declared = {o.name: o for o in FORMAT.writer_options}
    assert declared["precision"].default == "source"
    assert declared["precision"].choices == ("source", "double", "float")


@pytest.mark.parametrize("ext", [".usda", ".usdc"])
@pytest.mark.parametrize("layout", ["overlay", "flatten"])
def test_maya_style_double_translate_float_orient_and_scale_keep_names_and_types(tmp_path, layout, ext):
    src = os.path.join(FIXTURES, "trs.usda")  # double3 translate, quatf orient, float3 scale
    out = tmp_path / f"o{ext}"
    keybake.save(read_usd(src), str(out), usd_layout=layout)
    stage, _, ops = ops_of(out)
    assert ops == [("xformOp:translate", "double3"), ("xformOp:orient", "quatf"), ("xformOp:scale", "float3")]
    assert_no_type_conflict(stage, "/World/Box")
    assert_plays_like(stage, src, "/World/Box", [0, 12, 24, 48], 1e-6)
    assert [t.name for t in read_usd(str(out)).tracks] == ["/World/Box"]


def test_double_and_float_still_force_every_op(tmp_path):
    src = os.path.join(FIXTURES, "trs.usda")
    for precision, want in (("double", ("double3", "quatd", "double3")), ("float", ("float3", "quatf", "float3"))):
        out = tmp_path / f"{precision}.usda"
        keybake.save(read_usd(src), str(out), precision=precision)
        stage, _, ops = ops_of(out)
        assert tuple(t for _, t in ops) == want
        assert_no_type_conflict(stage, "/World/Box")
        assert_plays_like(stage, src, "/World/Box", [0, 12, 24, 48], 1e-5)


def test_an_op_the_source_lacks_takes_the_precision_of_the_same_channel(tmp_path):
    src = os.path.join(FIXTURES, "euler.usda")  # float rotate ops
    out = tmp_path / "e.usda"
    keybake.save(read_usd(src), str(out), usd_ops="trs")
    stage, src_stage = Usd.Stage.Open(str(out)), Usd.Stage.Open(src)
    seen = set()
    for prim in stage.Traverse():
        xf = UsdGeom.Xformable(prim)
        for op in xf.GetOrderedXformOps() if xf else []:
            if op.GetOpName() == "xformOp:orient":
                src_rot = [o for o in UsdGeom.Xformable(src_stage.GetPrimAtPath(prim.GetPath())).GetOrderedXformOps()
                           if "rotate" in o.GetOpName()]
                want = {"float": "quatf", "double": "quatd", "half": "quath"}[
                    str(src_rot[0].GetAttr().GetTypeName()).rstrip("3")]
                assert str(op.GetAttr().GetTypeName()) == want
                seen.add(want)
        assert_no_type_conflict(stage, prim.GetPath())
    assert seen == {"quatf", "quatd"}  # float3 rotateXYZ / float rotateY, and double3 rotateZYX


QUATD_SOURCE = """#usda 1.0
(
    timeCodesPerSecond = 24
)
def Xform "A"
{
    quatd xformOp:orient.timeSamples = { 0: (1, 0, 0, 0), 10: (0.70710678118654757, 0, 0.70710678118654757, 0) }
    quatd xformOp:orient:keybake = (1, 0, 0, 0)
    quatd xformOp:orient:keybake2 = (1, 0, 0, 0)
    double3 xformOp:translate.timeSamples = { 0: (0, 0, 0), 10: (1, 2, 3) }
    uniform token[] xformOpOrder = ["xformOp:translate", "xformOp:orient"]
}
"""


@pytest.mark.parametrize("ext", [".usda", ".usdc"])
def test_quatd_orient_and_an_existing_quatd_orient_keybake_give_no_type_conflict_with_float(tmp_path, ext):
    src = tmp_path / "src.usda"
    src.write_text(QUATD_SOURCE)
    out = tmp_path / f"f{ext}"
    keybake.save(read_usd(str(src)), str(out), precision="float")
    stage, xf, ops = ops_of(out, "/A")
    orient = [name for name, _ in ops if name.startswith("xformOp:orient")]
    assert len(orient) == 1 and orient[0] not in ("xformOp:orient", "xformOp:orient:keybake", "xformOp:orient:keybake2")
    assert dict(ops)[orient[0]] == "quatf"
    assert_no_type_conflict(stage, "/A")
    assert_plays_like(stage, str(src), "/A", [0, 5, 10], 1e-5)
    # the default keeps the source's own quatd op under its own name
    keybake.save(read_usd(str(src)), str(tmp_path / "s.usda"))
    _, _, ops = ops_of(tmp_path / "s.usda", "/A")
    assert ops[:2] == [("xformOp:translate", "double3"), ("xformOp:orient", "quatd")]
