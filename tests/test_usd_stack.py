"""The bulk op-stack route (keybake.formats.usd.stack) against OpenUSD's own GetLocalTransformation.

The reader and the ``source`` origin compose a prim's local matrices with
numpy from op values read once per prim.  The oracle is OpenUSD itself:
``UsdGeomXformable.GetLocalTransformation(t)`` at the keys (the reader's
route) and at times between, before and after them (the origin's route,
OpenUSD's own lerp / slerp / held interpolation).  The route claims equality
bit for bit (which keeps the golden bakes byte-identical); the tolerance
check first says by how much it missed if it ever does.
"""
from __future__ import annotations

import glob
import os

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st
from pxr import Gf, Sdf, Tf, Usd, UsdGeom

import keybake
from keybake.formats.usd.origin import UsdXformOrigin, local_trs
from keybake.formats.usd.stack import composable, local_rows, op_values

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
Op = UsdGeom.XformOp
EULER = ("XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX")
KINDS = ["translate", "scale", "orient", "rotateX", "rotateY", "rotateZ", "transform"] + [f"rotate{o}" for o in EULER]
PRECISIONS = {"double": Op.PrecisionDouble, "float": Op.PrecisionFloat, "half": Op.PrecisionHalf}
QUAT = {"double": Gf.Quatd, "float": Gf.Quatf, "half": Gf.Quath}


def _oracle(xf, times) -> np.ndarray:
    return np.array([xf.GetLocalTransformation(Usd.TimeCode(float(t))) for t in times], dtype=np.float64).reshape(-1, 4, 4)


def _ours(xf, times, samples=None):
    ops = xf.GetOrderedXformOps()
    times = np.asarray(times, dtype=np.float64)
    return local_rows(ops, {op.GetOpName(): op_values(op, times, samples) for op in ops}, len(times))


def assert_same_as_usd(got, want, what=""):
    assert got is not None, f"{what}: the stack was not composed"
    scale = np.maximum(np.abs(want), 1.0)
    worst = float(np.nanmax(np.abs(got - want) / scale)) if want.size else 0.0
    assert np.allclose(got, want, rtol=0, atol=1e-9 * scale.max(), equal_nan=True), f"{what}: off by {worst:.3g}"
    assert np.array_equal(got, want, equal_nan=True), f"{what}: within {worst:.3g} but not bit for bit"


def _value(kind, precision, rng):
    if kind == "orient":
        q = rng.normal(size=4)
        q *= rng.choice([1.0, rng.uniform(0.5, 2.0)]) / np.linalg.norm(q)  # OpenUSD takes non-unit ones too
        return QUAT[precision](*q.tolist())
    if kind in ("rotateX", "rotateY", "rotateZ"):
        return float(rng.uniform(-720, 720))
    if kind == "scale":
        return Gf.Vec3d(*(rng.uniform(0.1, 4.0, 3) * rng.choice([-1.0, 1.0], 3)).tolist())
    if kind == "translate":
        return Gf.Vec3d(*rng.uniform(-1e3, 1e3, 3).tolist())
    if kind == "transform":
        m = np.eye(4)
        m[:3, :] = rng.uniform(-3, 3, (3, 4))
        return Gf.Matrix4d(*m.T.reshape(-1).tolist())  # row-vector: translation in the last row
    return Gf.Vec3d(*rng.uniform(-720, 720, 3).tolist())


op_spec = st.tuples(st.sampled_from(KINDS), st.sampled_from(sorted(PRECISIONS)), st.booleans(),
                    st.sampled_from(["samples", "samples", "shared", "default", "blocked", "none"]))


def _build(stage, path, specs, pivot, seed, layer):
    """A prim on ``stage`` with the ops of ``specs``, values authored in ``layer``; the key times used."""
    rng = np.random.default_rng(seed)
    xf = UsdGeom.Xform.Define(stage, path)
    shared = np.unique(np.round(rng.uniform(0, 30, 6), 2))
    with Usd.EditContext(stage, layer):
        for k, (kind, precision, inverse, authoring) in enumerate(specs):
            if kind == "transform":
                precision, inverse = "double", inverse and k % 2 == 0  # an inverted transform: OpenUSD composes it
            op = xf.AddXformOp(getattr(Op, "Type" + kind[0].upper() + kind[1:]), PRECISIONS[precision], f"o{k}", inverse)
            attr = op.GetAttr()
            if authoring == "none":
                continue
            if authoring == "default":
                attr.Set(_value(kind, precision, rng))
                continue
            times = shared if authoring == "shared" else np.unique(np.round(rng.uniform(0, 30, rng.integers(1, 6)), 2))
            for t in times.tolist():
                attr.Set(_value(kind, precision, rng), t)
            if authoring == "blocked":
                attr.Set(Sdf.ValueBlock(), float(times[len(times) // 2]))
        if pivot:  # a pivot pair around the ops (adjacent when there are none between)
            piv = xf.AddTranslateOp(Op.PrecisionDouble, "pivot")
            piv.GetAttr().Set(Gf.Vec3d(*rng.uniform(-5, 5, 3).tolist()))
            order = list(xf.GetXformOpOrderAttr().Get())
            at = int(rng.integers(0, len(order)))
            order = order[:at] + [order[-1]] + order[at:-1]
            order.insert(at + 1 + int(rng.integers(0, len(order) - at)), "!invert!xformOp:translate:pivot")
            xf.GetXformOpOrderAttr().Set(order)
    return xf


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(specs=st.lists(op_spec, min_size=1, max_size=5), pivot=st.booleans(), seed=st.integers(0, 2 ** 31),
       held=st.booleans(), offset=st.sampled_from([None, (10.0, 2.0), (-3.5, 0.5)]))
@example(specs=[("translate", "double", False, "shared"), ("orient", "double", False, "shared")], pivot=False,
         seed=1, held=False, offset=None)  # the benchmark's stack
@example(specs=[("rotateXYZ", "float", True, "samples"), ("orient", "half", True, "samples"),
                ("scale", "half", True, "blocked")], pivot=True, seed=2, held=False, offset=(10.0, 2.0))
def test_composed_stack_is_usds_matrix(specs, pivot, seed, held, offset):
    stage = Usd.Stage.CreateInMemory()
    layer = stage.GetRootLayer()
    if offset is not None:  # the ops' samples in a sublayer with a layer offset (scale 2: stage time = 2 t + 10)
        sub = Sdf.Layer.CreateAnonymous(".usda")
        layer.subLayerPaths.append(sub.identifier)
        layer.subLayerOffsets[0] = Sdf.LayerOffset(*offset)
        layer = sub
    if held:
        stage.SetInterpolationType(Usd.InterpolationTypeHeld)
    xf = _build(stage, "/P", specs, pivot, seed, layer)
    ops = xf.GetOrderedXformOps()
    keys = np.unique(np.concatenate([np.asarray(op.GetTimeSamples(), dtype=np.float64) for op in ops] + [np.zeros(1)]))
    between = np.linspace(keys[0] - 3.0, keys[-1] + 3.0, 97)
    for what, times in (("keys", keys), ("between keys", np.union1d(between, keys))):
        want = _oracle(xf, times)
        if not composable(ops):
            assert _ours(xf, times) is None
            continue
        assert_same_as_usd(_ours(xf, times), want, what)
        samples: dict = {}  # the origin's reuse of the reader's samples gives the same values
        _ours(xf, keys, samples)
        assert_same_as_usd(_ours(xf, times, samples), want, what + " (reused samples)")


def test_inverted_transform_is_left_to_openusd():
    stage = Usd.Stage.CreateInMemory()
    xf = UsdGeom.Xform.Define(stage, "/P")
    op = xf.AddTransformOp(Op.PrecisionDouble, "m", isInverseOp=True)
    op.GetAttr().Set(Gf.Matrix4d(2.0), 0.0)
    assert not composable(xf.GetOrderedXformOps())
    assert _ours(xf, [0.0]) is None


def _fixture_prims():
    for path in sorted(glob.glob(os.path.join(REPO, "fixtures", "**", "*.usd*"), recursive=True)):
        if "golden" in path.split(os.sep) or not path.endswith((".usda", ".usdc")):
            continue
        try:
            stage = Usd.Stage.Open(path)
        except Tf.ErrorException:  # the error-case fixtures
            continue
        if stage is None:
            continue
        for prim in stage.Traverse():
            xf = UsdGeom.Xformable(prim)
            try:
                animated = xf and any(op.GetNumTimeSamples() or op.GetAttr().HasSpline() for op in xf.GetOrderedXformOps())
            except Tf.ErrorException:  # ops the reader refuses before composing (vet_ops)
                continue
            if animated:
                yield os.path.relpath(path, REPO), str(prim.GetPath())


FIXTURE_PRIMS = list(_fixture_prims())


@pytest.mark.parametrize("path,prim", FIXTURE_PRIMS[:200])
def test_every_fixture_prim_composes_as_usd(path, prim):
    """Splines, Maya pivot stacks, clips, offsets, mirrors: every animated fixture prim, at its keys and between."""
    stage = Usd.Stage.Open(os.path.join(REPO, path))
    xf = UsdGeom.Xformable(stage.GetPrimAtPath(prim))
    ops = xf.GetOrderedXformOps()
    keys = np.unique(np.concatenate([np.asarray(op.GetTimeSamples(), dtype=np.float64) for op in ops] + [np.zeros(1)]))
    times = np.union1d(keys, np.linspace(keys[0] - 1.0, keys[-1] + 1.0, 61))
    if not composable(ops):  # e.g. an op of a value type OpenUSD does not evaluate (the reader refuses it)
        return
    with np.errstate(all="ignore"):
        got = _ours(xf, times)
    assert_same_as_usd(got, _oracle(xf, times), f"{path} {prim}")


def test_fixtures_cover_the_routes():
    assert len(FIXTURE_PRIMS) >= 20


def test_origin_evaluates_as_usd_with_the_readers_samples(tmp_path):
    """The origin a read gives (reusing the reader's samples) and a fresh, unpickled one agree with OpenUSD."""
    import pickle

    path = str(tmp_path / "in.usda")
    stage = Usd.Stage.CreateNew(path)
    xf = _build(stage, "/P", [("translate", "double", False, "samples"), ("orient", "double", False, "samples"),
                              ("scale", "float", False, "samples")], True, 5, stage.GetRootLayer())
    stage.Save()
    track = keybake.load(path).tracks[0]
    times = np.linspace(-2.0, 33.0, 211)
    want = local_trs(_oracle(xf, times), zero_scale_ok=True)[:3]
    fresh = pickle.loads(pickle.dumps(track.origin))
    assert isinstance(fresh, UsdXformOrigin)
    for origin in (track.origin, fresh):
        for got, ref in zip(origin.evaluate(times), want):
            assert np.array_equal(got, ref)


@pytest.mark.parametrize("gap", [5e-7, 2e-6])
def test_samples_closer_than_a_microframe_are_held(gap):
    """OpenUSD holds the lower of two samples within 1e-6 of each other (GfIsClose) instead of interpolating."""
    stage = Usd.Stage.CreateInMemory()
    xf = UsdGeom.Xform.Define(stage, "/P")
    t_op, o_op = xf.AddTranslateOp(), xf.AddOrientOp(Op.PrecisionDouble)
    for t, v, q in ((1.0, (0, 0, 0), Gf.Quatd(1, 0, 0, 0)), (1.0 + gap, (8, 0, 0), Gf.Quatd(0, 0, 1, 0))):
        t_op.Set(Gf.Vec3d(*v), t)
        o_op.Set(q, t)
    times = np.array([0.5, 1.0, 1.0 + gap / 3, 1.0 + gap / 2, 1.0 + gap, 2.0])
    assert_same_as_usd(_ours(xf, times), _oracle(xf, times))
