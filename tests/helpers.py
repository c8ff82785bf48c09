"""Shared test helpers: hypothesis strategies, an independent reference
implementation of resampling (scipy / pytransform3d / numpy, never keybake's
maths), and comparison utilities.

The reference ("oracle") reads keybake JSON documents itself, so golden files
and CLI runs can be checked against something that shares no code with the
library under test.
"""
from __future__ import annotations

import json
import os
import sys

from fractions import Fraction

import numpy as np
from hypothesis import strategies as st

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
FIXTURES = os.path.join(REPO, "fixtures")
ARM = os.path.join(FIXTURES, "examples", "arm.json")

#: Tolerances of issue 2: rotation error in degrees, translation in units.
ROT_TOL_DEG = 1e-6
POS_TOL = 1e-9


# -- hypothesis strategies ----------------------------------------------------

def _normalised(v):
    v = np.asarray(v, dtype=np.float64)
    return v / np.linalg.norm(v)


@st.composite
def unit_quats(draw):
    """A unit quaternion (w, x, y, z), any sign, as a float64 array of 4."""
    v = draw(st.lists(st.floats(-1.0, 1.0, allow_nan=False), min_size=4, max_size=4)
             .filter(lambda c: np.linalg.norm(c) > 0.1))
    return _normalised(v)


@st.composite
def key_times(draw, min_keys=2, max_keys=6):
    """Strictly increasing, unevenly spaced key times."""
    n = draw(st.integers(min_keys, max_keys))
    start = draw(st.floats(-50.0, 50.0, allow_nan=False))
    gaps = draw(st.lists(st.floats(0.05, 20.0), min_size=n - 1, max_size=n - 1))
    times = start + np.concatenate([[0.0], np.cumsum(gaps)])
    return times


@st.composite
def tracks_strategy(draw, min_keys=2, max_keys=6, translation_scale=10.0):
    """A random track as a dict of numpy arrays: times, translation, rotation, scale.

    Rotations have arbitrary signs (sign flips between keys are common).
    """
    times = draw(key_times(min_keys, max_keys))
    n = len(times)
    rot = np.array([draw(unit_quats()) for _ in range(n)])
    f = st.floats(-translation_scale, translation_scale, allow_nan=False)
    trans = np.array(draw(st.lists(st.lists(f, min_size=3, max_size=3), min_size=n, max_size=n)))
    sc = np.array(draw(st.lists(st.lists(st.floats(0.1, 5.0), min_size=3, max_size=3), min_size=n, max_size=n)))
    return dict(times=times, translation=trans, rotation=rot, scale=sc)


def make_track(d, name="/T"):
    import keybake

    return keybake.Track(name=name, times=d["times"], translation=d.get("translation"),
                         rotation=d.get("rotation"), scale=d.get("scale"))


def make_anim(*tracks, tcps=24.0, fps=24.0, start=None, end=None):
    import keybake

    tracks = [t if isinstance(t, keybake.Track) else make_track(t, f"/T{i}") for i, t in enumerate(tracks)]
    return keybake.Animation(tracks=tracks, time_codes_per_second=tcps, frames_per_second=fps,
                             start_time_code=start, end_time_code=end)


def doc_from_arrays(*tracks, tcps=24, fps=24, start=None, end=None):
    """A keybake JSON document (dict) from track dicts of arrays."""
    doc = {"format": "keybake", "version": 1, "timeCodesPerSecond": tcps, "framesPerSecond": fps}
    if start is not None:
        doc["startTimeCode"] = start
    if end is not None:
        doc["endTimeCode"] = end
    doc["tracks"] = []
    for i, t in enumerate(tracks):
        out = {"name": t.get("name", f"/T{i}")}
        for k, v in t.items():
            if k != "name":
                out[k] = v.tolist() if isinstance(v, np.ndarray) else v
        doc["tracks"].append(out)
    return doc


# -- rotation helpers (scipy) -------------------------------------------------

def R(q_wxyz):
    """scipy Rotation of w-first quaternions."""
    from scipy.spatial.transform import Rotation

    return Rotation.from_quat(np.asarray(q_wxyz, dtype=np.float64), scalar_first=True)


def rot_err_deg(qa, qb):
    """Angle (degrees) of the rotation between w-first quaternions, via scipy."""
    return np.degrees((R(qa).inv() * R(qb)).magnitude())


def sequence_order(order: str) -> str:
    """scipy's extrinsic sequence for a USD order: 'XYZ' (R = Rz Ry Rx) -> 'xyz'."""
    return order.lower()


def scipy_from_usd_euler(degrees, order):
    """scipy Rotation of USD-order Euler angles listed x, y, z."""
    from scipy.spatial.transform import Rotation

    deg = np.atleast_2d(np.asarray(degrees, dtype=np.float64))
    if order in ("X", "Y", "Z"):
        order = "XYZ"
    seq = deg[:, ["XYZ".index(c) for c in order]]
    return Rotation.from_euler(sequence_order(order), seq, degrees=True)


# -- the reference implementation ---------------------------------------------

def oracle_keys(raw: dict) -> dict:
    """Keys of one JSON track, decoded with scipy only."""
    from scipy.linalg import polar
    from scipy.spatial.transform import Rotation

    times = np.asarray(raw["times"], dtype=np.float64)
    n = len(times)

    def rows(name, default, width):
        a = np.asarray(raw.get(name, [default]), dtype=np.float64).reshape(-1, width)
        return np.repeat(a, n, axis=0) if len(a) == 1 and n > 1 else a

    euler = order = None
    if "matrix" in raw:
        m = np.asarray(raw["matrix"], dtype=np.float64).reshape(-1, 4, 4)
        rots, scales = [], []
        for a in m[:, :3, :3]:
            u, p = polar(a)
            assert np.linalg.det(u) > 0, "oracle handles positive determinants only"
            rots.append(u)
            scales.append(np.diag(p))
        q = Rotation.from_matrix(np.array(rots)).as_quat(scalar_first=True)
        return dict(times=times, translation=m[:, :3, 3], rotation=q, scale=np.array(scales),
                    euler=None, order=None)
    if "euler" in raw:
        order = raw["euler"]["order"]
        euler = rows_e = np.asarray(raw["euler"]["degrees"], dtype=np.float64).reshape(-1, 3)
        euler = np.repeat(rows_e, n, axis=0) if len(rows_e) == 1 and n > 1 else rows_e
        q = scipy_from_usd_euler(euler, order).as_quat(scalar_first=True)
    elif "axisAngle" in raw:
        aa = rows("axisAngle", [1, 0, 0, 0], 4)
        axis = aa[:, :3] / np.linalg.norm(aa[:, :3], axis=1, keepdims=True)
        q = Rotation.from_rotvec(axis * np.radians(aa[:, 3:4])).as_quat(scalar_first=True)
    else:
        q = rows("rotation", [1, 0, 0, 0], 4)
        q = q / np.linalg.norm(q, axis=1, keepdims=True)
    return dict(times=times, translation=rows("translation", [0, 0, 0], 3), rotation=q,
                scale=rows("scale", [1, 1, 1], 3), euler=euler, order=order)


def continuous(q):
    """Sign-continuous copy of a (n, 4) quaternion sequence (plain loop)."""
    q = np.array(q, dtype=np.float64)
    for i in range(1, len(q)):
        if np.dot(q[i - 1], q[i]) < 0:
            q[i] = -q[i]
    return q


def oracle_local_times(t, first, last, mode):
    """Extrapolation written from the SPEC's words, one sample at a time."""
    out = []
    period = last - first
    for x in np.asarray(t, dtype=np.float64):
        if first <= x <= last or period == 0 or mode == "hold":
            out.append(min(max(x, first), last))
        elif mode == "loop":
            out.append(first + (x - first) % period)
        else:  # pingpong: forwards, then backwards, repeat
            phase = (x - first) % (2 * period)
            out.append(first + (phase if phase <= period else 2 * period - phase))
    return np.array(out)


def exact_grid(start: float, end: float, step) -> np.ndarray:
    """``start + k·step`` for ``k = 0 … floor((end − start)/step)``, each the exact rational rounded once
    (numbers as their shortest decimals), plus ``end`` when the grid misses it (issue 9 §7)."""
    s, e = Fraction(repr(float(start))), Fraction(repr(float(end)))
    step = Fraction(repr(step)) if isinstance(step, float) else Fraction(step)
    count = int((e - s) // step) + 1
    t = [float(s + k * step) for k in range(count)]
    if t[-1] < float(e):
        t.append(float(e))
    return np.array(t)


def oracle_sample_times(doc: dict, args: list) -> np.ndarray:
    """Sample times of ``keybake resample`` from the CLI args (SPEC §5), independently."""
    opt = {}
    keep = "--keep-keys" in args
    for i, a in enumerate(args):
        if a in ("--fps", "--step", "--times", "--start", "--end"):
            opt[a] = args[i + 1]
    keys = np.concatenate([np.asarray(t["times"], float) for t in doc["tracks"]])
    start = float(opt.get("--start", doc.get("startTimeCode", keys.min())))
    end = float(opt.get("--end", doc.get("endTimeCode", keys.max())))
    if "--times" in opt:
        t = np.array([float(x) for x in opt["--times"].split(",")])
        t = t[(t >= start) & (t <= end)]
    else:
        tcps = doc.get("timeCodesPerSecond", 24)
        if "--step" in opt:
            step = Fraction(opt["--step"])
        else:
            step = Fraction(repr(float(tcps))) / Fraction(opt.get("--fps", repr(float(doc.get("framesPerSecond", tcps)))))
        t = exact_grid(start, end, step)
    if keep:
        t = np.union1d(t, keys[(keys >= start) & (keys <= end)])
    return t


def _interval(times, t):
    """Bracketing key index i and parameter u for each local sample time."""
    i = np.clip(np.searchsorted(times, t, side="right") - 1, 0, len(times) - 2)
    u = np.clip((t - times[i]) / (times[i + 1] - times[i]), 0.0, 1.0)
    return i, u


def oracle_evaluate(keys: dict, t, method="slerp", extrapolate="hold"):
    """Reference evaluation of one track's keys at times ``t``.

    Returns translation (m, 3), rotation (m, 4) w-first, scale (m, 3).
    slerp: scipy Slerp; screw: pytransform3d ScLERP; dlb: blend of
    pytransform3d dual quaternions; euler: scipy from_euler of lerped
    angles; translation/scale: np.interp.
    """
    import pytransform3d.transformations as pt
    from scipy.spatial.transform import Rotation, Slerp

    kt = keys["times"]
    q = continuous(keys["rotation"])
    tr, sc = keys["translation"], keys["scale"]
    local = oracle_local_times(t, kt[0], kt[-1], extrapolate)
    m = len(local)
    if len(kt) == 1:
        return np.repeat(tr, m, 0), np.repeat(q, m, 0), np.repeat(sc, m, 0)
    lerp = lambda a: np.stack([np.interp(local, kt, a[:, c]) for c in range(a.shape[1])], axis=1)  # noqa: E731
    i, u = _interval(kt, local)
    if method == "step":
        j = np.where(u >= 1.0, i + 1, i)
        return tr[j], q[j], sc[j]
    t_out, s_out = lerp(tr), lerp(sc)
    if method == "slerp":
        r_out = Slerp(kt, Rotation.from_quat(q, scalar_first=True))(local).as_quat(scalar_first=True)
    elif method == "nlerp":
        r = (1 - u)[:, None] * q[i] + u[:, None] * q[i + 1]
        r_out = r / np.linalg.norm(r, axis=1, keepdims=True)
    elif method == "euler":
        if keys.get("euler") is not None:
            ang, order = keys["euler"], keys["order"]
        else:
            ang, order = np.unwrap(Rotation.from_quat(q, scalar_first=True).as_euler("xyz", degrees=True), period=360, axis=0), "XYZ"
        r_out = scipy_from_usd_euler(lerp(ang), order).as_quat(scalar_first=True)
    elif method in ("screw", "dlb"):
        dq = np.array([pt.dual_quaternion_from_pq(np.r_[tr[k], q[k]]) for k in range(len(kt))])
        t_out, r_out = np.empty((m, 3)), np.empty((m, 4))
        for k in range(m):
            a, b = dq[i[k]], dq[i[k] + 1]
            if method == "screw":
                pq = pt.pq_from_dual_quaternion(pt.dual_quaternion_sclerp(a, b, u[k]))
                t_out[k], r_out[k] = pq[:3], pq[3:]
            else:
                blend = (1 - u[k]) * a + u[k] * b
                r, d = blend[:4], blend[4:]
                rn = np.dot(r, r)
                rc = r * np.array([1, -1, -1, -1])
                t_out[k] = 2 * _hamilton(d, rc)[1:] / rn
                r_out[k] = r / np.sqrt(rn)
    elif method == "cubic":  # scipy's C2 splines (issue 11)
        from scipy.interpolate import CubicSpline
        from scipy.spatial.transform import RotationSpline

        r_out = RotationSpline(kt, Rotation.from_quat(q, scalar_first=True))(local).as_quat(scalar_first=True)
        t_out = CubicSpline(kt, tr, bc_type="not-a-knot")(local) if len(kt) > 1 else t_out
        s_out = CubicSpline(kt, sc, bc_type="not-a-knot")(local) if len(kt) > 1 else s_out
    elif method == "squad":
        t_out, r_out, s_out = _oracle_squad(kt, q, tr, sc, i, u)
    elif method == "screw-spline":
        # the defining property, valid for keys on ONE screw motion (the golden case is built so):
        # ScLERP from the first to the last key at the fraction of the time span
        d0, d1 = (pt.dual_quaternion_from_pq(np.r_[tr[k], q[k]]) for k in (0, -1))
        pq = np.array([pt.pq_from_dual_quaternion(pt.dual_quaternion_sclerp(d0, d1, (x - kt[0]) / (kt[-1] - kt[0])))
                       for x in local])
        t_out, r_out = pq[:, :3], pq[:, 3:]
        s_out = np.stack([np.interp(local, kt, sc[:, c]) for c in range(3)], axis=1)
    else:
        raise ValueError(method)
    return t_out, r_out, s_out


def _oracle_squad(kt, q, tr, sc, i, u):
    """Squad written from its formulas: inner points s_k = q_k exp(a_k),
    a_k = −(h⁻ L⁺ + h⁺ L⁻)/(2(h⁻ + h⁺)) (half rotation vectors to the neighbours, by
    scipy), slerps on S³; translation/scale Hermite with central-difference tangents."""
    from scipy.spatial.transform import Rotation

    n = len(kt)
    rot = Rotation.from_quat(q, scalar_first=True)
    inner = q.copy()
    tan = [np.zeros((n, 3)), np.zeros((n, 3))]
    for k in range(n):
        for j, a in enumerate((tr, sc)):
            lo, hi = max(k - 1, 0), min(k + 1, n - 1)
            tan[j][k] = (a[hi] - a[lo]) / (kt[hi] - kt[lo])
        if 0 < k < n - 1:
            hm, hp = kt[k] - kt[k - 1], kt[k + 1] - kt[k]
            lp = (rot[k].inv() * rot[k + 1]).as_rotvec() / 2
            lm = (rot[k].inv() * rot[k - 1]).as_rotvec() / 2
            a = -(hm * lp + hp * lm) / (2 * (hm + hp))
            ang = np.linalg.norm(a)
            e = np.r_[np.cos(ang), np.sin(ang) * a / ang] if ang > 0 else np.r_[1.0, 0, 0, 0]
            inner[k] = _hamilton(q[k], e)

    def slerp4(a, b, x):
        th = np.arccos(np.clip(a @ b, -1, 1))
        return a if th < 1e-12 else (np.sin((1 - x) * th) * a + np.sin(x * th) * b) / np.sin(th)

    r_out = np.array([slerp4(slerp4(q[k], q[k + 1], x), slerp4(inner[k], inner[k + 1], x), 2 * x * (1 - x))
                      for k, x in zip(i, u)])

    def hermite(a, m):
        h = (kt[i + 1] - kt[i])[:, None]
        x = u[:, None]
        return ((2 * x**3 - 3 * x**2 + 1) * a[i] + (x**3 - 2 * x**2 + x) * h * m[i]
                + (-2 * x**3 + 3 * x**2) * a[i + 1] + (x**3 - x**2) * h * m[i + 1])

    return hermite(tr, tan[0]), r_out, hermite(sc, tan[1])


def _hamilton(p, q):
    pw, px, py, pz = p
    qw, qx, qy, qz = q
    return np.array([pw * qw - px * qx - py * qy - pz * qz, pw * qx + px * qw + py * qz - pz * qy,
                     pw * qy - px * qz + py * qw + pz * qx, pw * qz + px * qy - py * qx + pz * qw])


def assert_track_matches(got_t, got_r, got_s, exp_t, exp_r, exp_s, *, label="", rot_tol=ROT_TOL_DEG,
                         pos_tol=POS_TOL, scale_tol=1e-9):
    """Assert rotation (degrees, sign-free), translation and scale agree; readable message."""
    err = rot_err_deg(got_r, exp_r)
    dt = np.linalg.norm(np.asarray(got_t) - exp_t, axis=1)
    ds = np.abs(np.asarray(got_s) - exp_s).max(axis=1)
    problems = []
    for name, e, tol in (("rotation (deg)", err, rot_tol), ("translation", dt, pos_tol), ("scale", ds, scale_tol)):
        if np.max(e) > tol:
            k = int(np.argmax(e))
            problems.append(f"{label} {name}: worst error {np.max(e):.3g} > {tol:g} at sample {k}")
    assert not problems, "\n".join(problems)


def load_json(path):
    with open(path) as f:
        return json.load(f)


def import_bench(name: str):
    """The module ``bench/<name>.py`` (the bench folder is not a package; it is on sys.path only while importing)."""
    import importlib

    bench = os.path.join(REPO, "bench")
    sys.path.insert(0, bench)
    try:
        return importlib.import_module(name)
    finally:
        sys.path.remove(bench)

