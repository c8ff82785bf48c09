"""The two USD baselines of ``bench/run.py``, written plainly as a user would.

    python bench/usd_baselines.py write-only SAMPLES.npz SOURCE OUTPUT
    python bench/usd_baselines.py td-style   SAMPLES.npz SOURCE OUTPUT

Both write the same thing keybake's default bake writes (an overlay layer
that sublayers SOURCE, with ``over`` prims carrying time-sampled
``xformOp:translate`` (double3), ``xformOp:orient`` (quatd),
``xformOp:scale`` (double3) and a fresh ``xformOpOrder``), in the format of
OUTPUT's extension.

* write-only: the samples are precomputed (``SAMPLES.npz``); the script only
  authors them with ``Sdf.ChangeBlock`` + ``layer.SetTimeSample`` and saves.
* td-style: opens the stage, evaluates ``GetLocalTransformation`` per prim
  per frame, decomposes it with ``Gf.Transform`` and calls ``Attribute.Set``
  per sample (the sample times come from SAMPLES.npz; the values do not).
"""
from __future__ import annotations

import os
import sys

import numpy as np
from pxr import Gf, Sdf, Usd, UsdGeom

OPS = ["xformOp:translate", "xformOp:orient", "xformOp:scale"]


def _sublayer(source, output):
    rel = os.path.relpath(os.path.abspath(source), os.path.dirname(os.path.abspath(output)))
    return rel if rel.startswith(".") else "./" + rel


def write_only(npz, source, output):
    data = np.load(npz)
    paths = [str(p) for p in data["paths"]]
    times = data["times"].tolist()
    layer = Sdf.Layer.CreateNew(output)
    layer.subLayerPaths.append(_sublayer(source, output))
    layer.timeCodesPerSecond = 24.0
    layer.framesPerSecond = 24.0
    layer.startTimeCode = times[0]
    layer.endTimeCode = times[-1]
    with Sdf.ChangeBlock():
        for j, path in enumerate(paths):
            prim = Sdf.CreatePrimInLayer(layer, path)
            prim.specifier = Sdf.SpecifierOver
            ta = Sdf.AttributeSpec(prim, OPS[0], Sdf.ValueTypeNames.Double3)
            oa = Sdf.AttributeSpec(prim, OPS[1], Sdf.ValueTypeNames.Quatd)
            sa = Sdf.AttributeSpec(prim, OPS[2], Sdf.ValueTypeNames.Double3)
            order = Sdf.AttributeSpec(prim, "xformOpOrder", Sdf.ValueTypeNames.TokenArray,
                                      variability=Sdf.VariabilityUniform)
            order.default = OPS
            tp, op, sp = ta.path, oa.path, sa.path
            for t, v, q, s in zip(times, data["translation"][j].tolist(), data["rotation"][j].tolist(),
                                  data["scale"][j].tolist()):
                layer.SetTimeSample(tp, t, Gf.Vec3d(*v))
                layer.SetTimeSample(op, t, Gf.Quatd(*q))
                layer.SetTimeSample(sp, t, Gf.Vec3d(*s))
    layer.Save()


def td_style(npz, source, output):
    times = np.load(npz)["times"].tolist()
    src = Usd.Stage.Open(source)
    out = Usd.Stage.CreateNew(output)
    out.GetRootLayer().subLayerPaths.append(_sublayer(source, output))
    out.SetTimeCodesPerSecond(src.GetTimeCodesPerSecond())
    out.SetFramesPerSecond(src.GetFramesPerSecond())
    out.SetStartTimeCode(times[0])
    out.SetEndTimeCode(times[-1])
    for prim in src.Traverse():
        xf = UsdGeom.Xformable(prim)
        if not xf or not any(op.GetNumTimeSamples() for op in xf.GetOrderedXformOps()):
            continue
        dst = UsdGeom.Xformable(out.OverridePrim(prim.GetPath()))
        dst.ClearXformOpOrder()
        t_op = dst.AddTranslateOp(UsdGeom.XformOp.PrecisionDouble)
        r_op = dst.AddOrientOp(UsdGeom.XformOp.PrecisionDouble)
        s_op = dst.AddScaleOp(UsdGeom.XformOp.PrecisionDouble)
        for t in times:
            tc = Usd.TimeCode(t)
            m = Gf.Transform(xf.GetLocalTransformation(tc))
            t_op.Set(m.GetTranslation(), tc)
            r_op.Set(Gf.Quatd(m.GetRotation().GetQuat()), tc)
            s_op.Set(m.GetScale(), tc)
    out.Save()


if __name__ == "__main__":
    mode, npz, source, output = sys.argv[1:5]
    {"write-only": write_only, "td-style": td_style}[mode](npz, source, output)
