"""Helpers of the spline tests: evaluate any method by name on Track lists.

The oracles (scipy RotationSpline / CubicSpline / Slerp, pytransform3d
ScLERP, closed-form geometry) live in the tests themselves; this module only
runs keybake.
"""
from __future__ import annotations

import numpy as np

import keybake
from keybake.interpolate import build_keys, build_query
from keybake.methods import cubic, screw_spline, squad

SPLINES = {
    "cubic": (cubic.prepare_cubic, cubic.evaluate_cubic, cubic.derivative_cubic),
    "squad": (squad.prepare_squad, squad.evaluate_squad, squad.derivative_squad),
    "screw-spline": (screw_spline.prepare_screw_spline, screw_spline.evaluate_screw_spline,
                     screw_spline.derivative_screw_spline),
}


def _query(tracks, times):
    keys = build_keys(tracks, euler=False)
    local = [np.clip(times, t.times[0], t.times[-1]) for t in tracks]
    return keys, build_query(keys, local)


def sample(method, tracks, times):
    """(translation, rotation, scale) shaped (tracks, m, 3/4/3) of ``method`` at ``times``."""
    times = np.asarray(times, dtype=np.float64)
    if method not in SPLINES:
        t, r, s, _ = keybake.evaluate(tracks, times, method=method)
        return t, r, s
    prepare, evaluate, _ = SPLINES[method]
    keys, q = _query(tracks, times)
    m = len(q.u)
    out = np.empty((m, 3)), np.empty((m, 4)), np.empty((m, 3))
    evaluate(prepare(keys), q, *out)
    n = len(tracks)
    return tuple(a.reshape(n, len(times), -1) for a in out)


def derivative(method, tracks, times, order):
    """(linear, angular) shaped (tracks, m, 3): velocity (order 1) or acceleration (2) per time code."""
    prepare, _, deriv = SPLINES[method]
    keys, q = _query(tracks, np.asarray(times, dtype=np.float64))
    lin, ang = deriv(prepare(keys), q, order)
    n = len(tracks)
    return lin.reshape(n, len(times), 3), ang.reshape(n, len(times), 3)
