"""A USD prim of translate / orient / scale ops plays as slerp: the fidelity check need not evaluate it.

The claim (``keybake.formats.usd.stack.plays_as_slerp``) is proven here
against OpenUSD's own evaluation on random stacks, and the shortcut is shown
to skip exactly the stacks it may skip.
"""
from __future__ import annotations

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation
from pxr import Gf, Usd, UsdGeom

import keybake
from keybake.fidelity import measure_fidelity
from keybake.formats.usd.origin import UsdXformOrigin

OPS = ("translate", "orient", "scale")


def _stage(path, ops, *, precision=UsdGeom.XformOp.PrecisionDouble, extra=None):
    stage = Usd.Stage.CreateNew(str(path))
    xf = UsdGeom.Xform.Define(stage, "/A")
    if extra == "rotateXYZ":
        op = xf.AddRotateXYZOp()
        op.Set(Gf.Vec3d(0, 0, 0), 0.0)
        op.Set(Gf.Vec3d(0, 0, 170), 10.0)
    for kind, samples in ops:
        op = {"translate": xf.AddTranslateOp, "orient": xf.AddOrientOp, "scale": xf.AddScaleOp}[kind](precision)
        for t, v in samples:
            value = Gf.Quatd(*v) if kind == "orient" else Gf.Vec3d(*v)
            if precision == UsdGeom.XformOp.PrecisionFloat:
                value = Gf.Quatf(*v) if kind == "orient" else Gf.Vec3f(*v)
            op.Set(value) if t is None else op.Set(value, t)
    stage.Save()
    return str(path)


def _value(draw, kind):
    if kind == "orient":
        q = np.array(draw(st.lists(st.floats(-1, 1), min_size=4, max_size=4)))
        q = q / np.linalg.norm(q) if np.linalg.norm(q) > 1e-3 else np.array([1.0, 0, 0, 0])
        return tuple(q)
    lo = 0.05 if kind == "scale" else -100.0
    return tuple(draw(st.lists(st.floats(lo, 100.0), min_size=3, max_size=3)))


@st.composite
def stacks(draw):
    kinds = [k for k in OPS if draw(st.booleans())] or ["orient"]
    ops = []
    for kind in kinds:
        if draw(st.integers(0, 4)) == 0:
            ops.append((kind, [(None, _value(draw, kind))]))  # a default: constant
            continue
        times = sorted(draw(st.sets(st.integers(0, 48), min_size=1, max_size=5)))
        values = [_value(draw, kind) for _ in times]
        if kind == "orient":  # exact half turns: see test_a_half_turn_between_orient_samples_is_evaluated
            assume(all(abs(np.dot(a, b)) > 1e-3 for a, b in zip(values[:-1], values[1:])))
        ops.append((kind, list(zip(map(float, times), values))))
    if not any(t is not None for _, s in ops for t, _ in s):
        ops[0] = (ops[0][0], [(0.0, _value(draw, ops[0][0])), (24.0, _value(draw, ops[0][0]))])
    return ops


@settings(max_examples=40, deadline=None)
@given(ops=stacks())
def test_openusd_plays_a_translate_orient_scale_stack_exactly_as_slerp(tmp_path_factory, ops):
    path = _stage(tmp_path_factory.mktemp("s") / "a.usda", ops)
    (track,) = keybake.load(path).tracks
    assert track.origin.plays_as == "slerp"
    probes = np.linspace(track.times[0], track.times[-1], 97)
    t, r, s, _ = keybake.evaluate([track], probes, method="slerp")
    # the oracle: OpenUSD's own local matrices (row vectors: M = S · R · T), against T·R·S built here with scipy
    stage = Usd.Stage.Open(path)
    xf = UsdGeom.Xformable(stage.GetPrimAtPath("/A"))
    usd = np.array([np.array(xf.GetLocalTransformation(Usd.TimeCode(float(x)))) for x in probes])
    ours = np.zeros_like(usd)
    ours[:, :3, :3] = s[0][:, :, None] * Rotation.from_quat(r[0][:, [1, 2, 3, 0]]).as_matrix().transpose(0, 2, 1)
    ours[:, 3, :3], ours[:, 3, 3] = t[0], 1.0
    size = 1.0 + np.abs(usd).max()
    assert np.abs(ours - usd).max() < 1e-9 * size


KEYED = [("translate", [(0.0, (0, 0, 0)), (10.0, (1, 2, 3))]), ("orient", [(0.0, (1, 0, 0, 0)), (10.0, (0.6, 0, 0, 0.8))])]


@pytest.mark.parametrize("case, kwargs, ops", [
    ("a rotateXYZ op (OpenUSD lerps Euler angles)", {"extra": "rotateXYZ"}, KEYED),
    ("float precision (OpenUSD interpolates in float)", {"precision": UsdGeom.XformOp.PrecisionFloat}, KEYED),
    ("a negative scale", {}, KEYED + [("scale", [(None, (-1.0, 1.0, 1.0))])]),
    ("scale before orient", {}, [KEYED[0], ("scale", [(0.0, (1, 1, 1)), (10.0, (2, 1, 1))]), KEYED[1]]),
])
def test_stacks_that_may_not_play_as_slerp_are_evaluated(tmp_path, monkeypatch, case, kwargs, ops):
    (track,) = keybake.load(_stage(tmp_path / "a.usda", ops, **kwargs)).tracks
    assert track.origin.plays_as is None, case
    calls = []
    original = UsdXformOrigin.evaluate
    monkeypatch.setattr(UsdXformOrigin, "evaluate", lambda self, times: calls.append(1) or original(self, times))
    measure_fidelity([track], "slerp")
    assert calls, case


def test_the_shortcut_skips_openusd_only_for_the_method_it_names_and_held_extrapolation(tmp_path, monkeypatch):
    (track,) = keybake.load(_stage(tmp_path / "a.usda", KEYED)).tracks
    calls = []
    original = UsdXformOrigin.evaluate
    monkeypatch.setattr(UsdXformOrigin, "evaluate", lambda self, times: calls.append(1) or original(self, times))
    (entry,) = measure_fidelity([track], "slerp")
    assert not calls and entry["probes"] > 0 and entry["maxRotDeg"] == 0.0
    measure_fidelity([track], "screw")
    measure_fidelity([track], "slerp", extrapolate="loop")
    assert len(calls) == 2


def test_a_half_turn_between_orient_samples_is_evaluated(tmp_path):
    """GfSlerp and keybake may turn opposite ways across an exact half turn (found by the property above)."""
    ops = [("orient", [(0.0, (1.0, 0.0, 0.0, 0.0)), (24.0, (0.0, 0.0, 0.0, 1.0))])]
    (track,) = keybake.load(_stage(tmp_path / "a.usda", ops)).tracks
    assert track.origin.plays_as is None
    (entry,) = measure_fidelity([track], "slerp")
    assert entry["probes"] > 0  # measured against OpenUSD, whichever way each turns


def test_plays_as_survives_pickling(tmp_path):
    import pickle

    (track,) = keybake.load(_stage(tmp_path / "a.usda", KEYED)).tracks
    assert pickle.loads(pickle.dumps(track.origin)).plays_as == "slerp"
