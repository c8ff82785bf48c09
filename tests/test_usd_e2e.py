"""End-to-end USD through the CLI, with OpenUSD itself (and scipy) as the oracle.

Expected values never come from keybake: they are USD's own evaluation of the
input (``GetLocalTransformation``, ``Get`` at key times) or scipy's Slerp /
matrix exponential applied to the values USD returns.  The cases with golden
files (fixtures/usd/golden/cases.json) are checked here with their exact CLI
flags, both freshly baked and as checked in.
"""
from __future__ import annotations

import glob
import json
import os

import numpy as np
import pytest
import scipy.linalg
from pxr import Gf, Sdf, Usd, UsdGeom, UsdSkel
from scipy.interpolate import CubicSpline
from scipy.spatial.transform import Rotation, RotationSpline, Slerp

from helpers import exact_grid
from usdhelpers import (GOLDEN, POS_TOL, ROT_TOL_DEG, assert_transforms_close, bake_json, fx, load_cases,
                        open_baked, run, split, tracks_by_key, transform_errors, trs_matrices, usd_key_times,
                        usd_local, validation_errors)

CASES = load_cases()
XFORM_FIXTURES = ["trs", "euler", "pivot", "matrix", "nested", "offset", "fps48"]
ALL_FIXTURES = XFORM_FIXTURES + ["skel"]
#: OpenUSD turns a ``quatf`` orient into a matrix through its real part in float
#: precision: at small angles ``GetLocalTransformation`` is off USD's own
#: (correctly slerped) quaternion by up to 2.2e-4 deg (fps48 at t=0.8, 1.49 deg).
#: Against that matrix we allow 3e-4 deg; against USD's interpolated quaternion
#: (``orient.Get(t)``) the bake is checked to 2e-5 deg (test_fps48_to_60_step_is_point_eight).
USD_QUATF_MATRIX_DEG = 3e-4
#: Tolerances (deg, units) per case: float-authored inputs get the issue's 2e-4;
#: inputs whose animated ops are double get a much tighter bound.
CASE_TOL = {"trs": (ROT_TOL_DEG, POS_TOL), "euler": (ROT_TOL_DEG, POS_TOL), "pivot": (ROT_TOL_DEG, POS_TOL),
            "matrix": (1e-9, 1e-9), "nested": (ROT_TOL_DEG, POS_TOL), "offset": (ROT_TOL_DEG, POS_TOL),
            "fps48": (USD_QUATF_MATRIX_DEG, POS_TOL), "skel": (ROT_TOL_DEG, POS_TOL),
            "pivot_cubic": (ROT_TOL_DEG, POS_TOL), "pivot_screw_spline": (ROT_TOL_DEG, POS_TOL),
            "pivot_squad": (ROT_TOL_DEG, POS_TOL),
            "spline_source": (1e-9, 1e-9), "spin5_source": (1e-9, 1e-9)}


def stage_of(name: str) -> Usd.Stage:
    return Usd.Stage.Open(fx(f"{name}.usda"))


def expected_times(start: float, end: float, step) -> list:
    """t_k = start + k·Δ exactly, rounded once, plus the end when the grid misses it (issue 9 §7)."""
    return exact_grid(start, end, step).tolist()


# --------------------------------------------------------------------------
# oracles (pxr + scipy only)
# --------------------------------------------------------------------------

def oracle_usd_eval(stage, track):
    """USD's own evaluation of the input at the sample times."""
    return usd_local(stage, track["name"], track["times"])


def oracle_screw(stage, track):
    """Constant-speed screw between USD's key poses (SE(3) geodesic via scipy expm/logm), scale lerped."""
    keys = np.array(usd_key_times(stage, track["name"]))
    km = usd_local(stage, track["name"], keys)
    kt, kr, ks = split(km)
    rigid = np.tile(np.eye(4), (len(keys), 1, 1))
    rigid[:, :3, :3], rigid[:, :3, 3] = kr, kt
    logs = [np.real(scipy.linalg.logm(np.linalg.inv(rigid[i]) @ rigid[i + 1])) for i in range(len(keys) - 1)]
    out = []
    for t in np.clip(track["times"], keys[0], keys[-1]):
        i = min(int(np.searchsorted(keys, t, side="right")) - 1, len(keys) - 2)
        u = (t - keys[i]) / (keys[i + 1] - keys[i])
        m = rigid[i] @ scipy.linalg.expm(u * logs[i])
        s = (1 - u) * ks[i] + u * ks[i + 1]
        m[:3, :3] = m[:3, :3] * s[None, :]
        out.append(m)
    return np.array(out)


def skel_oracle(stage, anim_path):
    """{joint: (times -> (translations, rotations wxyz, scales))} from scipy on USD's key values."""
    anim = UsdSkel.Animation(stage.GetPrimAtPath(anim_path))
    joints = [str(j) for j in anim.GetJointsAttr().Get()]
    attrs = {"translations": anim.GetTranslationsAttr(), "rotations": anim.GetRotationsAttr(),
             "scales": anim.GetScalesAttr()}
    keys = np.array(sorted(set().union(*(a.GetTimeSamples() for a in attrs.values()))))

    def values(name, t):
        v = attrs[name].Get(Usd.TimeCode(float(t)))
        if name == "rotations":
            return np.array([[q.GetReal(), *q.GetImaginary()] for q in v])
        return np.array(v, dtype=float)

    kv = {name: np.array([values(name, t) for t in keys]) for name in attrs}

    def at(times):
        t = np.clip(np.asarray(times, float), keys[0], keys[-1])
        out = {}
        for j, joint in enumerate(joints):
            tr = np.stack([np.interp(t, keys, kv["translations"][:, j, c]) for c in range(3)], axis=-1)
            sc = np.stack([np.interp(t, keys, kv["scales"][:, j, c]) for c in range(3)], axis=-1)
            rot = Slerp(keys, Rotation.from_quat(kv["rotations"][:, j][:, [1, 2, 3, 0]]))(t)
            out[joint] = (tr, rot, sc)
        return out

    return joints, at


def _key_poses(stage, track):
    keys = np.array(usd_key_times(stage, track["name"]))
    kt, kr, ks = split(usd_local(stage, track["name"], keys))
    return keys, kt, kr, ks, np.clip(np.asarray(track["times"], float), keys[0], keys[-1])


def _trs(t, r, s):
    m = np.tile(np.eye(4), (len(t), 1, 1))
    m[:, :3, :3], m[:, :3, 3] = r * s[:, None, :], t
    return m


def oracle_cubic(stage, track):
    """scipy's RotationSpline and not-a-knot CubicSpline through USD's key poses (issue 11's cubic)."""
    keys, kt, kr, ks, t = _key_poses(stage, track)
    rot = RotationSpline(keys, Rotation.from_matrix(kr))(t).as_matrix()
    spline = lambda v: CubicSpline(keys, v, bc_type="not-a-knot")(t)  # noqa: E731
    return _trs(spline(kt), rot, spline(ks))


def oracle_squad(stage, track):
    """Squad written from its formulas (tests/helpers.py) through USD's key poses (issue 11's squad)."""
    from helpers import _oracle_squad

    keys, kt, kr, ks, t = _key_poses(stage, track)
    q = Rotation.from_matrix(kr).as_quat(scalar_first=True)
    q *= np.where(np.cumsum(np.r_[0, np.sum(q[1:] * q[:-1], axis=1) < 0]) % 2, -1.0, 1.0)[:, None]
    i = np.clip(np.searchsorted(keys, t, side="right") - 1, 0, len(keys) - 2)
    u = (t - keys[i]) / (keys[i + 1] - keys[i])
    st, sq, ss = _oracle_squad(keys, q, kt, ks, i, u)
    return _trs(st, Rotation.from_quat(sq, scalar_first=True).as_matrix(), ss)


def oracle_hinge_spline(stage, track):
    """Keys about ONE hinge: G(t) = G_0 expm(f(t) X), X the unit hinge twist (scipy logm of the first
    step) and f scipy's C2 cubic spline of the keys' hinge angles with chord end slopes, which is what
    a C2 spline of rigid motions on screw coordinates must be there (screw-spline)."""
    keys, kt, kr, ks, t = _key_poses(stage, track)
    g = _trs(kt, kr, np.ones_like(ks))
    rel = [np.real(scipy.linalg.logm(np.linalg.inv(g[0]) @ g[k])) for k in range(1, len(keys))]
    angle = lambda x: np.linalg.norm([x[2, 1], x[0, 2], x[1, 0]])  # noqa: E731
    unit = rel[0] / angle(rel[0])
    a = np.r_[0.0, [float(np.sum(x * unit) / np.sum(unit * unit)) for x in rel]]
    for x, ak in zip(rel, a[1:]):
        np.testing.assert_allclose(x, ak * unit, atol=1e-9, err_msg="keys not on one hinge")
    ends = ((1, (a[1] - a[0]) / (keys[1] - keys[0])), (1, (a[-1] - a[-2]) / (keys[-1] - keys[-2])))
    f = CubicSpline(keys, a, bc_type=ends)(t)
    m = np.array([g[0] @ scipy.linalg.expm(x * unit) for x in f])
    m[:, :3, :3] *= CubicSpline(keys, ks, bc_type="not-a-knot")(t)[:, None, :]
    return m


ORACLES = {"trs": oracle_usd_eval, "euler": oracle_usd_eval, "pivot": oracle_usd_eval, "matrix": oracle_screw,
           "nested": oracle_usd_eval, "offset": oracle_usd_eval, "fps48": oracle_usd_eval,
           "pivot_cubic": oracle_cubic, "pivot_screw_spline": oracle_hinge_spline, "pivot_squad": oracle_squad,
           "spline_source": oracle_usd_eval, "spin5_source": oracle_usd_eval}


def assert_xform_case(case, stage_in, doc):
    rot_tol, pos_tol = CASE_TOL[case]
    prims = [t for t in doc["tracks"] if t.get("joint") is None]
    assert prims, f"{case}: no baked prims"
    for track in prims:
        assert_transforms_close(trs_matrices(track), ORACLES[case](stage_in, track), rot_deg=rot_tol, pos=pos_tol,
                                scale=pos_tol, label=f"{case} {track['name']}")


def assert_skel_case(stage_in, doc, tol=2e-6):
    anim_path = "/World/Character/Skel/Walk"
    joints, at = skel_oracle(stage_in, anim_path)
    by = tracks_by_key(doc)
    assert {(anim_path, j) for j in joints} == set(by)
    for joint in joints:
        track = by[(anim_path, joint)]
        tr, rot, sc = at(track["times"])[joint]
        got = Rotation.from_quat(np.asarray(track["rotation"])[:, [1, 2, 3, 0]])
        assert np.degrees(np.max((got.inv() * rot).magnitude())) < ROT_TOL_DEG, joint
        np.testing.assert_allclose(track["translation"], tr, atol=tol, rtol=0, err_msg=joint)
        np.testing.assert_allclose(track["scale"], sc, atol=tol, rtol=0, err_msg=joint)


def usd_doc(stage, template: dict) -> dict:
    """The baked stage's values at the template's sample times, shaped like a JSON bake (read with pxr)."""
    tracks = []
    for t in template["tracks"]:
        if t.get("joint") is None:
            m = usd_local(stage, t["name"], t["times"])
            tr, r, s = split(m)
            q = Rotation.from_matrix(r).as_quat()[:, [3, 0, 1, 2]]
            tracks.append({"name": t["name"], "times": t["times"], "translation": tr, "rotation": q, "scale": s})
        else:
            anim = UsdSkel.Animation(stage.GetPrimAtPath(t["name"]))
            j = [str(x) for x in anim.GetJointsAttr().Get()].index(t["joint"])
            get = lambda a, tt: a.Get(Usd.TimeCode(float(tt)))[j]  # noqa: E731
            tracks.append({"name": t["name"], "joint": t["joint"], "times": t["times"],
                           "translation": [list(get(anim.GetTranslationsAttr(), tt)) for tt in t["times"]],
                           "rotation": [[q.GetReal(), *q.GetImaginary()]
                                        for q in (get(anim.GetRotationsAttr(), tt) for tt in t["times"])],
                           "scale": [list(get(anim.GetScalesAttr(), tt)) for tt in t["times"]]})
    return {"tracks": tracks}


# --------------------------------------------------------------------------
# the golden cases against their oracles (JSON bake, fresh USD bake, checked-in golden)
# --------------------------------------------------------------------------

@pytest.mark.parametrize("source", ["json", "usd", "golden"])
@pytest.mark.parametrize("case", sorted(CASES))
def test_golden_case_matches_oracle(tmp_path, case, source):
    spec = CASES[case]
    src = fx(spec["input"])
    stage_in = Usd.Stage.Open(src)
    doc = bake_json(src, str(tmp_path / "bake.json"), spec["args"])
    if source != "json":
        baked = os.path.join(GOLDEN, f"{case}.usda") if source == "golden" else str(tmp_path / "bake.usda")
        if source == "usd":
            run("resample", src, "-o", baked, *spec["args"])
        stage_out = open_baked(baked, src, spec["args"])
        for t in doc["tracks"]:  # the baked stage has exactly the sample times
            if t.get("joint") is None:
                assert usd_key_times(stage_out, t["name"]) == t["times"], t["name"]
        doc = usd_doc(stage_out, doc)
    if case == "skel":
        assert_skel_case(stage_in, doc, tol=2e-6 if source == "json" else 1e-3)  # scales are half3 in USD
    else:
        assert_xform_case(case, stage_in, doc)


# --------------------------------------------------------------------------
# method-specific claims
# --------------------------------------------------------------------------

def test_trs_slerp_equals_usd_at_60fps_and_times_are_correctly_rounded(tmp_path):
    """USD slerps orient (shortest arc, despite the sign-flipped key) and lerps translate/scale."""
    stage = stage_of("trs")
    doc = bake_json(fx("trs.usda"), str(tmp_path / "b.json"), ["--fps", "60", "--method", "slerp"])
    (track,) = doc["tracks"]
    assert track["times"] == expected_times(0.0, 48.0, 24 / 60) and len(track["times"]) == 121
    assert track["times"][3] == 1.2 != 3 * 0.4  # the exact 3·24/60, rounded once (issue 9 §7), not multiplied
    assert_transforms_close(trs_matrices(track), usd_local(stage, "/World/Box", track["times"]), label="trs")


def test_pivot_screw_equals_usd_and_slerp_cuts_the_corner(tmp_path):
    stage = stage_of("pivot")
    screw = bake_json(fx("pivot.usda"), str(tmp_path / "s.json"), ["--fps", "60", "--method", "screw"])
    slerp = bake_json(fx("pivot.usda"), str(tmp_path / "l.json"), ["--fps", "60", "--method", "slerp"])
    (ts,), (tl,) = screw["tracks"], slerp["tracks"]
    want = usd_local(stage, "/World/Door", ts["times"])
    assert_transforms_close(trs_matrices(ts), want, label="screw")
    # zero pitch: the screw output is also scipy's SE(3) geodesic between the keys
    assert_transforms_close(trs_matrices(ts), oracle_screw(stage, ts), rot_deg=1e-6, pos=1e-6, label="screw")
    # slerp: same rotation, but the translation is lerped along the chord
    rot, pos, _ = transform_errors(trs_matrices(tl), want)
    assert rot < ROT_TOL_DEG
    assert pos > 0.5, pos  # 170° about a pivot 1 unit away: the chord misses the arc by ~0.92 at mid-interval
    mid = ts["times"].index(12.0)
    chord_gap = np.linalg.norm(trs_matrices(tl)[mid][:3, 3] - want[mid][:3, 3])
    assert chord_gap > 1e-2, chord_gap
    # the pivot point itself stays put under screw (zero pitch)
    pivot = np.array([3.0, 0.0, 0.0, 1.0])
    moved = trs_matrices(ts) @ np.array([1.0, 0.0, 0.0, 1.0])
    np.testing.assert_allclose(moved, np.broadcast_to(pivot, moved.shape), atol=1e-6)


@pytest.mark.parametrize("prim", ["/World/Gimbal", "/World/Spin", "/World/Hinge"])
def test_euler_method_equals_usd_including_the_spin(tmp_path, prim):
    stage = stage_of("euler")
    doc = bake_json(fx("euler.usda"), str(tmp_path / "e.json"), ["--fps", "60", "--method", "euler",
                                                                 "--select", prim])
    (track,) = doc["tracks"]
    assert_transforms_close(trs_matrices(track), usd_local(stage, prim, track["times"]), label=prim)
    if prim == "/World/Spin":
        # keys 0 and 24 are the same rotation (0 and 360 degrees); slerp stands still, USD and euler spin
        slerp = bake_json(fx("euler.usda"), str(tmp_path / "s.json"), ["--fps", "60", "--select", prim])
        rot, _, _ = transform_errors(trs_matrices(slerp["tracks"][0]), usd_local(stage, prim, track["times"]))
        assert rot > 170, rot


def test_matrix_screw_vs_slerp_sanity(tmp_path):
    """USD lerps matrices (not an oracle between keys); both methods hit USD's keys and stay rigid."""
    stage = stage_of("matrix")
    args = ["--fps", "60"]
    screw = bake_json(fx("matrix.usda"), str(tmp_path / "s.json"), args + ["--method", "screw"])["tracks"][0]
    slerp = bake_json(fx("matrix.usda"), str(tmp_path / "l.json"), args + ["--method", "slerp"])["tracks"][0]
    ms, ml = trs_matrices(screw), trs_matrices(slerp)
    keys = usd_key_times(stage, "/World/Crate")
    at_keys = [screw["times"].index(k) for k in keys]
    assert_transforms_close(ms[at_keys], usd_local(stage, "/World/Crate", keys), rot_deg=1e-9, pos=1e-9, scale=1e-9)
    assert_transforms_close(ml[at_keys], usd_local(stage, "/World/Crate", keys), rot_deg=1e-9, pos=1e-9, scale=1e-9)
    # same rotation and scale (screw's rotation part is the slerp), different path for the translation
    rot, pos, sc = transform_errors(ms, ml)
    assert rot < 1e-9 and sc < 1e-12 and pos > 0.1
    # rigid: det = product of the lerped scales, while USD's own lerped matrix collapses mid-turn
    mid = screw["times"].index(12.0)
    assert np.linalg.det(ms[mid][:3, :3]) == pytest.approx(np.prod(screw["scale"][mid]), rel=1e-9)
    usd_mid = usd_local(stage, "/World/Crate", [12.0])[0]
    assert abs(np.linalg.det(usd_mid[:3, :3])) < 0.15 * np.prod(screw["scale"][mid])  # 0.398 vs 3.375


def test_fps48_to_60_step_is_point_eight(tmp_path):
    stage = stage_of("fps48")
    doc = bake_json(fx("fps48.usda"), str(tmp_path / "b.json"), ["--fps", "60"])
    (track,) = doc["tracks"]
    assert track["times"] == expected_times(0.0, 96.0, 48 / 60)
    assert_transforms_close(trs_matrices(track), usd_local(stage, "/World/Ball", track["times"]),
                            rot_deg=USD_QUATF_MATRIX_DEG, label="fps48")
    # USD's own slerp of the quatf orient, read as a quaternion (no float matrix conversion)
    orient = UsdGeom.Xformable(stage.GetPrimAtPath("/World/Ball")).GetOrderedXformOps()[1]
    assert orient.GetOpName() == "xformOp:orient"
    usd_q = Rotation.from_quat([[*q.GetImaginary(), q.GetReal()] for q in map(orient.Get, track["times"])])
    got = Rotation.from_quat(np.asarray(track["rotation"])[:, [1, 2, 3, 0]])
    assert np.degrees(np.max((got.inv() * usd_q).magnitude())) < 2e-5
    default = bake_json(fx("fps48.usda"), str(tmp_path / "d.json"), [])  # default: the source's 24 fps
    assert default["tracks"][0]["times"] == expected_times(0.0, 96.0, 2.0)


def test_layer_offset_keys_where_usd_shows_them(tmp_path):
    stage = stage_of("offset")
    want = usd_key_times(stage, "/World/Box")
    assert want == [10.0, 20.0, 50.0]  # authored at 0, 5, 20 under offset 10, scale 2
    run("convert", fx("offset.usda"), "-o", tmp_path / "k.json")
    with open(tmp_path / "k.json") as f:
        (track,) = json.load(f)["tracks"]
    assert track["times"] == want
    assert_transforms_close(trs_matrices(track), usd_local(stage, "/World/Box", want), label="offset keys")


# --------------------------------------------------------------------------
# the baked overlay evaluates to exactly the baked values
# --------------------------------------------------------------------------

@pytest.mark.parametrize("fixture,args,step", [
    ("trs", ["--fps", "60", "--method", "screw"], 0.4),
    ("trs", ["--fps", "60", "--method", "slerp", "--usd-ops", "matrix"], 0.4),
    ("euler", ["--fps", "60", "--method", "euler", "--usd-ops", "euler"], 0.4),
    ("fps48", ["--fps", "60", "--method", "screw"], 0.8),
    ("nested", ["--fps", "60", "--method", "dlb"], 0.4),
    ("offset", ["--step", "0.4", "--method", "screw"], 0.4),
])
def test_overlay_evaluates_to_the_json_bake(tmp_path, fixture, args, step):
    src = fx(f"{fixture}.usda")
    doc = bake_json(src, str(tmp_path / "b.json"), args)
    # exactness needs double ops: the default precision "source" keeps the fixtures' float ops
    run("resample", src, "-o", tmp_path / "b.usda", *args, "--precision", "double")
    stage = Usd.Stage.Open(str(tmp_path / "b.usda"))
    start, end = stage.GetStartTimeCode(), stage.GetEndTimeCode()
    times = expected_times(start, end, step)
    for track in doc["tracks"]:
        assert track["times"] == times
        assert usd_key_times(stage, track["name"]) == times, track["name"]
        got = usd_local(stage, track["name"], times)
        want = trs_matrices(track)
        if "euler" in args:  # authored angles evaluate to the same rotation, to float-free double accuracy
            np.testing.assert_allclose(got, want, atol=1e-9, rtol=0, err_msg=track["name"])
        else:
            np.testing.assert_allclose(got, want, atol=1e-12, rtol=0, err_msg=track["name"])


def test_overlay_skel_arrays_are_the_json_bake(tmp_path):
    src = fx("skel.usda")
    args = ["--fps", "60", "--method", "screw"]
    doc = bake_json(src, str(tmp_path / "b.json"), args)
    run("resample", src, "-o", tmp_path / "b.usda", *args)
    stage = Usd.Stage.Open(str(tmp_path / "b.usda"))
    anim = UsdSkel.Animation(stage.GetPrimAtPath("/World/Character/Skel/Walk"))
    joints = [str(j) for j in anim.GetJointsAttr().Get()]
    times = expected_times(0.0, 48.0, 0.4)
    for attr in (anim.GetTranslationsAttr(), anim.GetRotationsAttr(), anim.GetScalesAttr()):
        assert attr.GetTimeSamples() == times
    for track in doc["tracks"]:
        assert track["times"] == times
        j = joints.index(track["joint"])
        tr = np.array([anim.GetTranslationsAttr().Get(t)[j] for t in times], dtype=float)
        q = np.array([[v.GetReal(), *v.GetImaginary()] for v in (anim.GetRotationsAttr().Get(t)[j] for t in times)])
        sc = np.array([anim.GetScalesAttr().Get(t)[j] for t in times], dtype=float)
        np.testing.assert_allclose(tr, track["translation"], atol=1e-6, rtol=1e-6)  # float3
        np.testing.assert_allclose(q, track["rotation"], atol=1e-6)  # quatf, same sign
        np.testing.assert_allclose(sc, track["scale"], atol=1e-3)  # half3


# --------------------------------------------------------------------------
# every layout x ops: whole scene, validators clean
# --------------------------------------------------------------------------

@pytest.mark.parametrize("ops", ["trs", "matrix", "euler"])
@pytest.mark.parametrize("layout", ["overlay", "flatten", "delta"])
@pytest.mark.parametrize("fixture", ALL_FIXTURES)
def test_every_layout_and_ops_shows_the_scene_and_validates(tmp_path, fixture, layout, ops):
    src = fx(f"{fixture}.usda")
    out = str(tmp_path / "baked.usda")
    args = ["--fps", "60", "--method", "screw", "--usd-layout", layout, "--usd-ops", ops]
    run("resample", src, "-o", out, *args)
    assert validation_errors(out) == []
    stage_in = Usd.Stage.Open(src)
    stage_out = open_baked(out, src, args)
    for prim in stage_in.Traverse():
        got = stage_out.GetPrimAtPath(prim.GetPath())
        assert got and got.GetTypeName() == prim.GetTypeName(), f"{prim.GetPath()} missing or retyped"
    layer = Sdf.Layer.FindOrOpen(out)
    times = expected_times(layer.startTimeCode, layer.endTimeCode, layer.timeCodesPerSecond / 60)
    for prim in stage_in.Traverse():  # baked prims carry exactly the sample times
        if prim.IsA(UsdGeom.Xformable) and usd_key_times(stage_in, str(prim.GetPath())):
            assert usd_key_times(stage_out, str(prim.GetPath())) == times
    if layout == "overlay":
        assert list(Sdf.Layer.FindOrOpen(out).subLayerPaths) == [os.path.relpath(src, str(tmp_path))]
    if layout == "flatten":
        assert list(Sdf.Layer.FindOrOpen(out).subLayerPaths) == []


# --------------------------------------------------------------------------
# convert, inspect, diff
# --------------------------------------------------------------------------

@pytest.mark.parametrize("fixture", ALL_FIXTURES)
def test_convert_usd_json_usd_keeps_keys(tmp_path, fixture):
    src = fx(f"{fixture}.usda")
    run("convert", src, "-o", tmp_path / "a.json")
    run("convert", tmp_path / "a.json", "-o", tmp_path / "b.usda")
    stage_in, stage_out = Usd.Stage.Open(src), Usd.Stage.Open(str(tmp_path / "b.usda"))
    if fixture == "skel":
        path = "/World/Character/Skel/Walk"
        a, b = UsdSkel.Animation(stage_in.GetPrimAtPath(path)), UsdSkel.Animation(stage_out.GetPrimAtPath(path))
        keys = sorted(set(a.GetTranslationsAttr().GetTimeSamples()) | set(a.GetRotationsAttr().GetTimeSamples()))
        assert b.GetRotationsAttr().GetTimeSamples() == keys
        for t in keys:
            np.testing.assert_allclose(np.array(b.GetTranslationsAttr().Get(t)), np.array(a.GetTranslationsAttr().Get(t)),
                                       atol=1e-7)
            qa = np.array([[q.GetReal(), *q.GetImaginary()] for q in a.GetRotationsAttr().Get(t)])
            qb = np.array([[q.GetReal(), *q.GetImaginary()] for q in b.GetRotationsAttr().Get(t)])
            np.testing.assert_allclose(np.abs(np.sum(qa * qb, axis=1)), 1.0, atol=1e-6)
        return
    n = 0
    for prim in stage_in.Traverse():
        path = str(prim.GetPath())
        if not (prim.IsA(UsdGeom.Xformable) and usd_key_times(stage_in, path)):
            continue
        keys = usd_key_times(stage_in, path)
        assert usd_key_times(stage_out, path) == keys, path
        np.testing.assert_allclose(usd_local(stage_out, path, keys), usd_local(stage_in, path, keys),
                                   atol=1e-12, rtol=0, err_msg=path)
        n += 1
    assert n > 0


def test_convert_json_usd_json_keeps_keys(tmp_path):
    src = os.path.join(os.path.dirname(os.path.dirname(fx("x"))), "examples", "arm.json")
    run("convert", src, "-o", tmp_path / "ref.json")  # JSON -> JSON: the normalised form
    for ext in (".usda", ".usdc"):
        run("convert", src, "-o", tmp_path / f"a{ext}")
        run("convert", tmp_path / f"a{ext}", "-o", tmp_path / "b.json")
        with open(tmp_path / "ref.json") as f:
            ref = json.load(f)
        with open(tmp_path / "b.json") as f:
            got = json.load(f)
        assert [t["name"] for t in got["tracks"]] == [t["name"] for t in ref["tracks"]]
        for a, b in zip(ref["tracks"], got["tracks"]):
            assert b["times"] == a["times"]
            np.testing.assert_allclose(trs_matrices(b), trs_matrices(a), atol=1e-12, rtol=0)
        assert got["timeCodesPerSecond"] == ref["timeCodesPerSecond"]
        assert got["framesPerSecond"] == ref["framesPerSecond"]


def _usd_tracks(stage) -> dict:
    """{(name, joint): key count} computed with pxr."""
    out = {}
    for prim in stage.Traverse():
        path = str(prim.GetPath())
        if prim.IsA(UsdSkel.Animation):
            anim = UsdSkel.Animation(prim)
            keys = set(anim.GetTranslationsAttr().GetTimeSamples()) | set(anim.GetRotationsAttr().GetTimeSamples()) \
                | set(anim.GetScalesAttr().GetTimeSamples())
            for j in anim.GetJointsAttr().Get():
                out[(path, str(j))] = len(keys)
        elif prim.IsA(UsdGeom.Xformable) and usd_key_times(stage, path):
            out[(path, None)] = len(usd_key_times(stage, path))
    return out


@pytest.mark.parametrize("path", sorted(glob.glob(fx("*.usda"))), ids=os.path.basename)
def test_inspect_json_lists_every_track_with_key_counts(path):
    result = run("inspect", path, "--json")
    report = json.loads(result.stdout)
    want = _usd_tracks(Usd.Stage.Open(path))
    got = {(t["name"], t["joint"]): t["keys"] for t in report["tracks"]}
    assert got == want
    assert report["trackCount"] == len(want)
    assert isinstance(report["warnings"], list)
    for t in report["tracks"]:
        assert isinstance(t["warnings"], list)
        assert "maxAngularStepDeg" in t and "source" in t


def test_diff_across_formats(tmp_path):
    args = ["--fps", "60", "--method", "screw"]
    run("resample", fx("trs.usda"), "-o", tmp_path / "baked.usda", *args)
    run("resample", fx("trs.usda"), "-o", tmp_path / "baked.json", *args)
    run("diff", tmp_path / "baked.usda", tmp_path / "baked.json")
    run("diff", tmp_path / "baked.json", tmp_path / "baked.usda")
    # a deliberately perturbed copy (same folder, so its relative sublayer path stays valid)
    layer = Sdf.Layer.FindOrOpen(str(tmp_path / "baked.usda"))
    copy = Sdf.Layer.CreateAnonymous(".usda")
    copy.TransferContent(layer)
    attr = Sdf.Path("/World/Box.xformOp:translate")
    v = copy.QueryTimeSample(attr, 12.0)
    copy.SetTimeSample(attr, 12.0, Gf.Vec3d(v[0] + 0.01, v[1], v[2]))
    copy.Export(str(tmp_path / "perturbed.usda"))
    result = run("diff", tmp_path / "perturbed.usda", tmp_path / "baked.json", expect=1)
    assert "different" in result.output
    run("diff", tmp_path / "perturbed.usda", tmp_path / "baked.json", "--pos-tol", "0.02")


def test_golden_dir_has_a_golden_per_fixture():
    fixtures = {os.path.splitext(os.path.basename(p))[0] for p in glob.glob(fx("*.usda"))} - {"offset_sub"}
    assert fixtures <= {os.path.splitext(spec["input"])[0] for spec in CASES.values()}  # a case per fixture (or more)
    for case, spec in CASES.items():
        assert os.path.exists(fx(spec["input"])) and spec["description"]
        assert os.path.exists(os.path.join(GOLDEN, f"{case}.usda"))


def test_importing_the_usd_format_first_keeps_json_available(tmp_path):
    """Regression: importing the USD writer module first used to hide the JSON format."""
    import subprocess
    import sys
    code = ("import keybake.formats.usd.write, keybake, sys; "
            "keybake.save(keybake.load(sys.argv[1]), sys.argv[2])")
    subprocess.run([sys.executable, "-c", code, fx("trs.usda"), str(tmp_path / "k.json")], check=True)
    with open(tmp_path / "k.json") as f:
        assert json.load(f)["tracks"][0]["name"] == "/World/Box"
