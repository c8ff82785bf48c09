"""``squad``: Shoemake's spherical quadrangle, C1 on uneven key times.

Rotation on interval i (keys i, i+1, parameter u in [0, 1]):

    squad(u) = slerp(slerp(q_i, q_{i+1}, u), slerp(s_i, s_{i+1}, u), 2u(1 − u))

with one inner point per key ``s_i = q_i exp(a_i)``.  With the quaternion
logs to the neighbours ``L⁺ = log(q_i⁻¹ q_{i+1})``, ``L⁻ = log(q_i⁻¹ q_{i−1})``
and the interval lengths ``h⁻ = t_i − t_{i−1}``, ``h⁺ = t_{i+1} − t_i``, the
left and right time derivatives at the key are ``−(L⁻ + 2a)/h⁻`` and
``(L⁺ + 2a)/h⁺`` (in the body frame of q_i); equating them gives the only
inner point that makes squad C1 on uneven times,

    a_i = −(h⁻ L⁺ + h⁺ L⁻) / (2 (h⁻ + h⁺)),

and the key's body angular velocity is then the central difference
``2 (L⁺ − L⁻)/(t_{i+1} − t_{i−1})`` (2: quaternion logs are half rotation vectors).  For even spacing a_i is
Shoemake's ``−(L⁺ + L⁻)/4`` (uniform-time squad is C1 only for even spacing).
First and last keys: ``s = q`` (a = 0), i.e. the end interval's chord rate.

Translation and scale: cubic Hermite with the same central-difference
tangents ``m_i = (p_{i+1} − p_{i−1})/(t_{i+1} − t_{i−1})`` (uniform Catmull-Rom
for even spacing, its time-parameterised form for uneven spacing; not
centripetal, which reparameterises by distance and would break C1 in time),
chord tangents at the ends.  Each sample depends on keys i−1 … i+2 only.
"""
from __future__ import annotations

import numpy as np

from ..quaternion import SLERP_EPS, quat_conjugate, quat_multiply, quat_slerp
from .spline_method import SplineMethod
from .spline_support import (
    cubic_hermite_coefficients, horner_derivative, interval_lengths, quat_from_rotvec,
    rotvec_from_quat, track_of_key,
)

__all__ = ["prepare_squad", "evaluate_squad", "derivative_squad"]

#: Step in u of the central differences of squad's rotation derivatives.
FD_STEP = (1e-3, 2e-3)


def _log_to(q, i, j):
    """Quaternion logs (half rotation vectors) ``log(q_i⁻¹ q_j)`` on the short way."""
    rel = quat_multiply(quat_conjugate(q[i]), q[j])
    rel[rel[:, 0] < 0] *= -1.0
    return 0.5 * rotvec_from_quat(rel)


def _interior(offsets, K):
    tr = track_of_key(offsets)
    k = np.arange(K)
    return np.flatnonzero((k > offsets[:-1][tr]) & (k < offsets[1:][tr] - 1))


def prepare_squad(keys) -> dict:
    """Inner points and Hermite tables of ``squad`` for concatenated keys.

    ``keys``: the concatenated :class:`Keys` (float64, C order, as :func:`build_keys` makes them).
    """
    times, rotation, translation, scale, offsets = keys.times, keys.rotation, keys.translation, keys.scale, keys.offsets
    q = rotation
    K = len(times)
    dt, valid = interval_lengths(times, offsets)
    inner = q.copy()
    mid = _interior(offsets, K)
    values = np.concatenate([translation, scale], axis=1)
    slopes = np.zeros_like(values)
    iv = np.flatnonzero(valid)
    chord = np.zeros_like(values)
    chord[iv] = (values[iv + 1] - values[iv]) / dt[iv][:, None]
    slopes[iv] = chord[iv]  # first keys (and every key before the interior rule below)
    last = offsets[1:][np.diff(offsets) > 1] - 1
    slopes[last] = chord[last - 1]
    if len(mid):
        hm, hp = dt[mid - 1][:, None], dt[mid][:, None]
        a = -(hm * _log_to(q, mid, mid + 1) + hp * _log_to(q, mid, mid - 1)) / (2.0 * (hm + hp))
        inner[mid] = quat_multiply(q[mid], quat_from_rotvec(2.0 * a))
        slopes[mid] = (values[mid + 1] - values[mid - 1]) / (hm + hp)
    poly = cubic_hermite_coefficients(values, slopes, dt, valid)
    h = [dt[:, None] ** k for k in range(4)]
    nxt = np.minimum(np.arange(K) + 1, np.maximum(K - 1, 0))
    nxt[~valid] = np.flatnonzero(~valid)  # a track's last key: its own (zero-length) interval
    return dict(q=q, s=inner, dt=dt, poly=poly, outer=_arc_table(q, q[nxt]), inner=_arc_table(inner, inner[nxt]),
                base=np.ascontiguousarray(poly[:, 0]),
                powers=np.ascontiguousarray(np.stack([poly[:, k] * h[k] for k in (1, 2, 3)], axis=1)))


def _arc_table(a, b):
    """(K, 9) per interval: a/sin θ, b/sin θ, θ (the arc on S³); rows with θ < SLERP_EPS hold a, b, 0."""
    theta = 2.0 * np.arctan2(np.linalg.norm(b - a, axis=1), np.linalg.norm(b + a, axis=1))
    small = theta < SLERP_EPS
    inv = np.where(small, 1.0, 1.0 / np.where(small, 1.0, np.sin(theta)))[:, None]
    return np.ascontiguousarray(np.concatenate([a * inv, b * inv, np.where(small, 0.0, theta)[:, None]], axis=1))


def _arc(tab, i0, u):
    """Slerp of each sample's interval from a table of :func:`_arc_table` (nlerp where θ is 0)."""
    t = np.take(tab, i0, axis=0)
    theta = t[:, 8]
    w0, w1 = np.sin((1.0 - u) * theta), np.sin(u * theta)
    small = theta == 0.0
    if small.any():
        w0[small], w1[small] = 1.0 - u[small], u[small]
    out = t[:, :4] * w0[:, None]
    out += t[:, 4:8] * w1[:, None]
    if small.any():
        out[small] /= np.linalg.norm(out[small], axis=1, keepdims=True)
    return out


def _squad_rotation(state, i0, i1, u):
    """slerp(slerp(q_i, q_{i+1}, u), slerp(s_i, s_{i+1}, u), 2u(1 − u)) per sample (any u: for derivatives too)."""
    return quat_slerp(_arc(state["outer"], i0, u), _arc(state["inner"], i0, u), 2.0 * u * (1.0 - u),
                      shortest_path=False)


def evaluate_squad(state, query, out_t, out_r, out_s) -> None:
    """Fill (m, 3/4/3) buffers at samples ``(i0, i1, u)``."""
    i0, u = query.i0, query.u
    out_r[...] = _squad_rotation(state, i0, None, u)
    uu = np.stack([u, u * u, u * u * u], axis=1)
    ts = np.einsum("mk,mkc->mc", uu, np.take(state["powers"], i0, axis=0))
    ts += np.take(state["base"], i0, axis=0)
    out_t[...] = ts[:, :3]
    out_s[...] = ts[:, 3:]


def derivative_squad(state, query, order: int):
    """Linear (m, 3) and parent-frame angular (m, 3) velocity or acceleration per time code.

    Translation: the Hermite polynomial's derivative.  Rotation: 5-point
    central differences in u of the interval's closed form (which is smooth
    past u = 0 and 1, so no one-sided stencil is needed), then
    ``ω = 2 vec(q̇ q̄)`` and ``ω̇ = 2 vec(q̈ q̄)``; accurate to about 1e-10.
    """
    i0, i1, u = query.i0, query.i1, query.u
    dt = np.take(state["dt"], i0)
    linear = horner_derivative(np.take(state["poly"], i0, axis=0), u * dt, order)[:, :3]
    h = FD_STEP[order - 1]
    f = [_squad_rotation(state, i0, i1, u + k * h) for k in (-2, -1, 0, 1, 2)]
    if order == 1:
        dq = (f[0] - 8.0 * f[1] + 8.0 * f[3] - f[4]) / (12.0 * h)
    else:
        dq = (-f[0] + 16.0 * f[1] - 30.0 * f[2] + 16.0 * f[3] - f[4]) / (12.0 * h * h)
    safe = np.where(dt > 0, dt, 1.0) ** order
    dq = dq / safe[:, None]
    dq[dt == 0] = 0.0
    return linear, 2.0 * quat_multiply(dq, quat_conjugate(f[2]))[:, 1:]


class Squad(SplineMethod):
    name = "squad"
    summary = "Shoemake's squad (C1 on uneven times), Catmull-Rom translation and scale; local"
    continuity = 1
    prepare_tables, evaluate_tables = staticmethod(prepare_squad), staticmethod(evaluate_squad)
    derivative_tables = staticmethod(derivative_squad)
