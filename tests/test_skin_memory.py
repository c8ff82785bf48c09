"""Bounded memory: one prim's baked points are skinned and written in blocks of samples, never all at once.

Generated stages (a 3,969-vertex grid, two joints, 60 or 240 animated
samples): the 240-sample bake, held at once, is 240 × 3,969 × 3 doubles =
23 MB of points (and several times that of ``.usda`` text).  Baking and
writing, traced by ``tracemalloc`` (numpy's buffers and Python's text are
traced; OpenUSD's C++ heap is not, and holds no baked points for ``.usda``
output), must peak at less than a quarter of that, and no higher for 240
samples than for 60 (the old bake held every sample: its peak grew 4×).
Correctness of what is written: the overlay read back by OpenUSD equals
``UsdSkel``'s own skinning at a few samples.
"""
from __future__ import annotations

import tracemalloc
import warnings

import numpy as np
import pytest
from pxr import Gf, Usd, UsdGeom, UsdSkel, Vt

from keybake.skin.bake import bake_skinning
from keybake.skin.sequence import save_sequence
from keybake.skin.write import save_skin

V_SIDE = 63  # 3,969 vertices
BLOCK = 4096  # (sample, vertex) pairs per block: one sample of the grid per block


def _whole(samples: int) -> int:
    """Bytes of the grid's points across all samples (float64)."""
    return samples * V_SIDE * V_SIDE * 3 * 8


def _stage(path, samples: int):
    stage = Usd.Stage.CreateNew(str(path))
    stage.SetStartTimeCode(0)
    stage.SetEndTimeCode(samples - 1)
    root = UsdSkel.Root.Define(stage, "/Root")
    skel = UsdSkel.Skeleton.Define(stage, "/Root/Skel")
    skel.CreateJointsAttr(["a", "a/b"])
    bind = [Gf.Matrix4d(1), Gf.Matrix4d(1).SetTranslate(Gf.Vec3d(0, 1, 0))]
    skel.CreateBindTransformsAttr(Vt.Matrix4dArray(bind))
    skel.CreateRestTransformsAttr(Vt.Matrix4dArray([Gf.Matrix4d(1), Gf.Matrix4d(1).SetTranslate(Gf.Vec3d(0, 1, 0))]))
    anim = UsdSkel.Animation.Define(stage, "/Root/Skel/Anim")
    anim.CreateJointsAttr(["a", "a/b"])
    anim.CreateTranslationsAttr(Vt.Vec3fArray([(0, 0, 0), (0, 1, 0)]))
    anim.CreateScalesAttr(Vt.Vec3hArray([(1, 1, 1), (1, 1, 1)]))
    rot = anim.CreateRotationsAttr()
    for t in range(samples):
        angle = np.radians(60 * np.sin(t / 20))
        rot.Set(Vt.QuatfArray([Gf.Quatf(1), Gf.Quatf(float(np.cos(angle / 2)), 0, 0, float(np.sin(angle / 2)))]), t)
    UsdSkel.BindingAPI.Apply(skel.GetPrim()).CreateAnimationSourceRel().SetTargets([anim.GetPath()])
    mesh = UsdGeom.Mesh.Define(stage, "/Root/Grid")
    u, v = np.meshgrid(np.linspace(-1, 1, V_SIDE), np.linspace(0, 2, V_SIDE))
    pts = np.stack([u.ravel(), v.ravel(), np.zeros(u.size)], axis=1)
    mesh.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(pts.astype(np.float32)))
    quads = [(r * V_SIDE + c, r * V_SIDE + c + 1, (r + 1) * V_SIDE + c + 1, (r + 1) * V_SIDE + c)
             for r in range(V_SIDE - 1) for c in range(V_SIDE - 1)]
    mesh.CreateFaceVertexCountsAttr([4] * len(quads))
    mesh.CreateFaceVertexIndicesAttr([i for q in quads for i in q])
    binding = UsdSkel.BindingAPI.Apply(mesh.GetPrim())
    binding.CreateSkeletonRel().SetTargets([skel.GetPath()])
    w = np.clip(pts[:, 1] - 0.5, 0, 1)
    binding.CreateJointIndicesPrimvar(False, 2).Set(Vt.IntArray([0, 1] * len(pts)))
    binding.CreateJointWeightsPrimvar(False, 2).Set(Vt.FloatArray(np.stack([1 - w, w], axis=1).ravel().tolist()))
    binding.CreateGeomBindTransformAttr(Gf.Matrix4d(1))
    _ = root
    stage.GetRootLayer().Save()
    return str(path)


@pytest.fixture(scope="module")
def stages(tmp_path_factory):
    folder = tmp_path_factory.mktemp("memory")
    return {n: _stage(folder / f"grid{n}.usda", n) for n in (60, 240)}


def _peak(run) -> int:
    tracemalloc.start()
    try:
        run()
        return tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()


def _overlay(src, out):
    save_skin(bake_skinning(src, method="source", fps=24, block=BLOCK), str(out))


def _sequence(src, out):
    save_sequence(bake_skinning(src, method="source", fps=24, space="world", block=BLOCK), str(out))


@pytest.mark.parametrize("write, name", [(_overlay, "baked.usda"), (_sequence, "g_###.ply")])
def test_the_peak_is_bounded_and_does_not_grow_with_the_samples(stages, tmp_path, write, name):
    peaks = {}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        (tmp_path / "warm").mkdir()
        write(stages[60], tmp_path / "warm" / name)  # first use imports trimesh's exporters: not the bake's memory
        for n, src in stages.items():
            (tmp_path / str(n)).mkdir()
            peaks[n] = _peak(lambda: write(src, tmp_path / str(n) / name))
    assert peaks[240] < _whole(240) / 4, f"peak {peaks[240] / 1e6:.1f} MB for {_whole(240) / 1e6:.1f} MB of points"
    assert peaks[240] < 1.25 * peaks[60], {n: f"{p / 1e6:.1f} MB" for n, p in peaks.items()}


def test_the_overlay_written_in_blocks_holds_usdskels_points(stages, tmp_path):
    src, samples = stages[60], 60
    out = tmp_path / "baked.usda"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        _overlay(src, out)
    ours = Usd.Stage.Open(str(out))
    attr = UsdGeom.Mesh(ours.GetPrimAtPath("/Root/Grid")).GetPointsAttr()
    assert len(attr.GetTimeSamples()) == samples
    oracle = Usd.Stage.Open(src)
    cache = UsdSkel.Cache()
    cache.Populate(UsdSkel.Root(oracle.GetPrimAtPath("/Root")), Usd.PrimDefaultPredicate)
    skinning = cache.GetSkinningQuery(oracle.GetPrimAtPath("/Root/Grid"))
    skel_query = cache.GetSkelQuery(UsdSkel.Skeleton(oracle.GetPrimAtPath("/Root/Skel")))
    for t in (0, 37, samples - 1):  # UsdSkel's own skinning of the same stage
        expected = Vt.Vec3fArray(UsdGeom.Mesh(oracle.GetPrimAtPath("/Root/Grid")).GetPointsAttr().Get())
        assert skinning.ComputeSkinnedPoints(skel_query.ComputeSkinningTransforms(t), expected, t)
        np.testing.assert_allclose(np.array(attr.Get(t)), np.array(expected), atol=1e-5)
