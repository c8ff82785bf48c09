"""USD entries of the error catalogue (issue 4).

The USD reader lives in ``keybake.formats.usd``; until it is merged
these tests skip.  The bad files are generated in ``tmp_path`` with pxr.
"""
from __future__ import annotations

import importlib.util
import os

import pytest

try:
    from errorcases import PRECIOUS, assert_one_error, assert_untouched, doc_bytes, good, run_cli, snapshot
except ImportError:  # pragma: no cover
    from .errorcases import PRECIOUS, assert_one_error, assert_untouched, doc_bytes, good, run_cli, snapshot

pxr = pytest.importorskip("pxr")
if importlib.util.find_spec("keybake.formats.usd") is None:
    pytest.skip("keybake.formats.usd is not merged yet", allow_module_level=True)

from pxr import Gf, Sdf, Usd, UsdGeom, UsdSkel, Vt  # noqa: E402


def _garbage(tmp_path):
    (tmp_path / "in.usda").write_text("#usda 1.0\nthis is { not [ USD\n")
    return "in.usda", ["keybake: error: in.usda: "]


def _truncated_usdc(tmp_path):
    stage = Usd.Stage.CreateNew(str(tmp_path / "full.usdc"))
    xf = UsdGeom.Xform.Define(stage, "/World/Arm")
    op = xf.AddTranslateOp()
    for t in range(50):
        op.Set(Gf.Vec3d(t, 0, 0), t)
    stage.GetRootLayer().Save()
    data = (tmp_path / "full.usdc").read_bytes()
    (tmp_path / "in.usdc").write_bytes(data[: len(data) // 2])
    return "in.usdc", ["keybake: error: in.usdc: "]


def _missing_sublayer(tmp_path):
    layer = Sdf.Layer.CreateNew(str(tmp_path / "in.usda"))
    layer.subLayerPaths.append("./missing_base.usda")
    layer.Save()
    return "in.usda", ["keybake: error: in.usda: ", "missing_base.usda"]


def _skel_mismatch(tmp_path):
    stage = Usd.Stage.CreateNew(str(tmp_path / "in.usda"))
    anim = UsdSkel.Animation.Define(stage, "/Rig/Anim")
    anim.CreateJointsAttr(Vt.TokenArray(["root", "root/arm"]))
    tr = anim.CreateTranslationsAttr()
    ro = anim.CreateRotationsAttr()
    sc = anim.CreateScalesAttr()
    for t in (0, 10):
        tr.Set(Vt.Vec3fArray([Gf.Vec3f(0, 0, 0)] * 3), t)  # 3 values for 2 joints
        ro.Set(Vt.QuatfArray([Gf.Quatf(1, 0, 0, 0)] * 2), t)
        sc.Set(Vt.Vec3hArray([Gf.Vec3h(1, 1, 1)] * 2), t)
    stage.GetRootLayer().Save()
    return "in.usda", ["keybake: error: in.usda: ", "/Rig/Anim", "expected 2", "got 3"]


def _matrix_zero_scale(tmp_path):
    stage = Usd.Stage.CreateNew(str(tmp_path / "in.usda"))
    xf = UsdGeom.Xform.Define(stage, "/World/M")
    op = xf.AddTransformOp()
    op.Set(Gf.Matrix4d(1), 0)
    zero = Gf.Matrix4d(1)
    zero.SetRow(1, Gf.Vec4d(0, 0, 0, 0))
    op.Set(zero, 12)
    op.Set(Gf.Matrix4d(1), 24)
    stage.GetRootLayer().Save()
    return "in.usda", ["keybake: error: in.usda: ", "/World/M", "12", "singular"]


USD_CASES = {
    "garbage-usda": _garbage,
    "truncated-usdc": _truncated_usdc,
    "missing-sublayer": _missing_sublayer,
    "skel-arrays-disagree-with-joints": _skel_mismatch,
    "matrix-op-zero-scale-at-one-key": _matrix_zero_scale,
}


@pytest.mark.parametrize("case", list(USD_CASES))
@pytest.mark.parametrize("out", ["out.json", "out.usda"])
def test_bad_usd_input(tmp_path, case, out):
    src, pieces = USD_CASES[case](tmp_path)
    dst = snapshot(tmp_path, out)
    result = run_cli(["resample", src, "-o", out], cwd=str(tmp_path))
    assert_one_error(result, *pieces)
    assert_untouched(dst)


def test_usd_write_failure_leaves_output_untouched(tmp_path, monkeypatch):
    """A USD writer that fails half-way leaves the old layer as it was."""
    from keybake.formats import FORMATS

    (tmp_path / "in.json").write_bytes(doc_bytes(good()))
    dst = snapshot(tmp_path, "out.usda")
    real = FORMATS["usd"]

    def failing(animation, tmp, **kw):
        real.write(animation, tmp, **kw)
        with open(tmp, "ab") as f:
            f.write(b"\n# half")
        raise OSError(28, "No space left on device")

    import dataclasses
    monkeypatch.setitem(FORMATS, "usd", dataclasses.replace(real, write=failing))
    result = run_cli(["resample", "in.json", "-o", "out.usda", "--usd-layout", "flatten"], cwd=str(tmp_path))
    assert_one_error(result, "keybake: error: out.usda: cannot write: No space left on device")
    assert_untouched(dst)
