"""Helpers of the spline tests: run keybake's public API by method name.

The oracles (scipy RotationSpline / CubicSpline / Slerp, pytransform3d
ScLERP, closed-form geometry) live in the tests themselves; this module only
runs keybake.
"""
from __future__ import annotations

import numpy as np

import keybake


def sample(method, tracks, times):
    """(translation, rotation, scale) shaped (tracks, m, 3/4/3) from ``keybake.evaluate``."""
    t, r, s, _ = keybake.evaluate(tracks, np.asarray(times, dtype=np.float64), method=method)
    return t, r, s


def derivative(method, tracks, times, order):
    """(linear, angular) shaped (tracks, m, 3): velocity (order 1) or acceleration (2) per time code."""
    return keybake.evaluate(tracks, np.asarray(times, dtype=np.float64), method=method, derivative=order)
