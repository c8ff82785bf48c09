"""``screw-spline``: a C2 rigid-motion spline whose special case is ScLERP.

It is the rotation spline of :mod:`cubic` transferred to rigid motions by
dual numbers (the principle of transference): on interval i the pose is

    G(t) = G_i · exp(φ̂_i(τ)),   φ̂_i(τ) = ĉ1 τ + ĉ2 τ² + ĉ3 τ³,   τ = t − t_i,

where ``φ̂ = φ + ε ρ`` is a dual vector (se(3) coordinates: rotation vector φ,
translational part ρ), ``ξ̂_i = log(G_i⁻¹ G_{i+1})`` the screw of interval i,
and every formula of the rotation spline — the Jacobian ``J_r(φ̂)``, its
inverse, the acceleration term, the block-tridiagonal system and its
fixed-point iteration — is evaluated in dual arithmetic.  The real part of
everything is exactly the rotation spline, the dual part carries the
translation, so rotation and translation stay coupled: keys on one screw
motion give ``φ̂_i(τ) = τ ξ̂`` (the ScLERP), and keys that all turn about one
hinge keep every point on its circle.  Body twist ``V̂ = J_r(φ̂) φ̂̇`` is
continuous, and so is its derivative (C2).  Scale: not-a-knot cubic, as in
``cubic``.  Derivation and references: docs/methods-splines.md.
"""
from __future__ import annotations

import numpy as np

from ..quaternion import quat_conjugate, quat_multiply, quat_rotate
from .base import Scratch
from .cubic import interval_rotvecs, rotation_coefficients, spline_rates
from .spline_method import SplineMethod
from .spline_sampling import evaluate_u_tables, u_tables
from .spline_support import (
    acceleration_term, interval_lengths, jacobian_coefficients, not_a_knot_coefficients, quat_from_rotvec,
)

__all__ = ["prepare_screw_spline", "evaluate_screw_spline", "derivative_screw_spline", "se3_log_translation"]


def _dot(a, b):
    return np.einsum("ij,ij->i", a, b)


def se3_log_translation(phi, t) -> np.ndarray:
    """ρ with ``J_l(φ) ρ = t``: ``ρ = t − ½ φ×t + γ φ×(φ×t)`` (the se(3) log's translational part)."""
    gamma = jacobian_coefficients(_dot(phi, phi), 0)["gamma"][:, None]
    c = np.cross(phi, t)
    return t - 0.5 * c + gamma * np.cross(phi, c)


def prepare_screw_spline(keys) -> dict:
    """Per-interval tables of ``screw-spline`` for the concatenated :class:`Keys`."""
    times, rotation, translation, scale, offsets = keys.times, keys.rotation, keys.translation, keys.scale, keys.offsets
    dt, valid = interval_lengths(times, offsets)
    r = interval_rotvecs(rotation, valid)
    rho = np.zeros_like(r)
    iv = np.flatnonzero(valid)
    local = quat_rotate(quat_conjugate(rotation[iv]), translation[iv + 1] - translation[iv])
    rho[iv] = se3_log_translation(r[iv], local)
    w, w_d, failed = spline_rates(r, rho, dt, valid, offsets, newton=True)
    (c1, c2, c3), (d1, d2, d3) = rotation_coefficients(r, rho, w, w_d, dt, valid)
    poly = not_a_knot_coefficients(times, scale, offsets)
    state = dict(q=rotation, p=translation, c1=c1, c2=c2, c3=c3, d1=d1, d2=d2, d3=d3,
                 dt=dt, poly=poly, unconverged=failed)
    # sample tables: φ and ρ rotated into the parent frame once per interval (R(a × b) = Ra × Rb)
    parent = [[quat_rotate(rotation, c) for c in cs] for cs in ((c1, c2, c3), (d1, d2, d3))]
    at_key = [translation] + [np.zeros_like(translation)] * 3
    state["u_tables"] = u_tables(rotation, (c1, c2, c3), dt,
                                 [np.concatenate([at_key[k], poly[:, k]], axis=1) for k in range(4)], extra=parent)
    return state


def _poly(state, names, i0, tau):
    c1, c2, c3 = (np.take(state[n], i0, axis=0) for n in names)
    tc = tau[:, None]
    value = ((c3 * tc + c2) * tc + c1) * tc
    rate = (3.0 * c3 * tc + 2.0 * c2) * tc + c1
    accel = 6.0 * c3 * tc + 2.0 * c2
    return value, rate, accel


def _alpha_beta(phi):
    """α = (1 − cos θ)/θ² = 2 sin²(θ/2)/θ², β = (θ − sin θ)/θ³ per sample (θ = |φ|), without cancellation.

    Where θ = 0 both multiply φ-cross products that vanish, so their value there is immaterial.
    """
    s = np.einsum("ij,ij->i", phi, phi)
    theta = np.sqrt(s)
    s[s == 0] = 1.0
    sh = np.sin(0.5 * theta)
    alpha = 2.0 * sh * sh / s
    beta = (theta - np.sin(theta)) / (s * np.where(theta > 0, theta, 1.0))
    small = np.flatnonzero(theta < 0.1)  # the closed form cancels: Taylor series (error < 1e-17)
    if len(small):
        z = s[small]
        beta[small] = 1 / 6 - z * (1 / 120 - z * (1 / 5040 - z * (1 / 362880 - z / 39916800)))
    return alpha, beta


def evaluate_screw_spline(state, query, out_t, out_r, out_s) -> None:
    """Fill (m, 3/4/3) buffers at samples ``(i0, u)``.

    ``G_i exp(φ̂)``: rotation ``q_i exp(φ)``, translation
    ``p_i + R_i J_l(φ) ρ = p_i + ρ_p + α φ_p×ρ_p + β φ_p×(φ_p×ρ_p)`` with the
    parent-frame ``φ_p = R_i φ``, ``ρ_p = R_i ρ``.
    """
    m = len(query.u)
    phi, rho = np.empty((m, 3)), np.empty((m, 3))
    evaluate_u_tables(state["u_tables"], query.i0, query.u, out_r, [phi, rho, out_t, out_s],
                      state.setdefault("scratch", Scratch()))
    alpha, beta = _alpha_beta(phi)
    c = _cross(phi, rho)
    out_t += rho
    out_t += alpha[:, None] * c
    c = _cross(phi, c)
    c *= beta[:, None]
    out_t += c


def _cross(a, b):
    out = np.empty_like(a)
    out[:, 0] = a[:, 1] * b[:, 2] - a[:, 2] * b[:, 1]
    out[:, 1] = a[:, 2] * b[:, 0] - a[:, 0] * b[:, 2]
    out[:, 2] = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
    return out


def _dual_right_jacobian_apply(phi, rho, v, v_d):
    """``J_r(φ + ερ)(v + ε v_d)`` -> (real, dual), with ``J_r = I − α[·]× + β[·]×²`` in dual numbers."""
    s = _dot(phi, phi)
    co = jacobian_coefficients(s, 1)
    a, b = co["alpha"][:, None], co["beta"][:, None]
    sd = (2.0 * _dot(phi, rho))[:, None]
    c = np.cross(phi, v)
    cc = np.cross(phi, c)
    real = v - a * c + b * cc
    c_d = np.cross(rho, v) + np.cross(phi, v_d)
    cc_d = np.cross(rho, c) + np.cross(phi, c_d)
    dual = v_d - (co["alpha1"][:, None] * sd * c + a * c_d) + (co["beta1"][:, None] * sd * cc + b * cc_d)
    return real, dual


def derivative_screw_spline(state, query, order: int):
    """Linear (m, 3) and parent-frame angular (m, 3) velocity (order 1) or acceleration (order 2), per time code.

    The body twist is ``V̂ = ω_b + ε v_b = J_r(φ̂) φ̂̇`` and its derivative
    ``J_r(φ̂) φ̂̈ + (d/dt J_r(φ̂)) φ̂̇``; in the parent frame ``ω = R ω_b``,
    ``ṗ = R v_b``, ``ω̇ = R ω̇_b``, ``p̈ = R (v̇_b + ω_b × v_b)``.
    """
    i0, u = query.i0, query.u
    tau = u * np.take(state["dt"], i0)
    phi, phid, phidd = _poly(state, ("c1", "c2", "c3"), i0, tau)
    rho, rhod, rhodd = _poly(state, ("d1", "d2", "d3"), i0, tau)
    q = quat_multiply(np.take(state["q"], i0, axis=0), quat_from_rotvec(phi))
    w_b, v_b = _dual_right_jacobian_apply(phi, rho, phid, rhod)
    if order == 1:
        return quat_rotate(q, v_b), quat_rotate(q, w_b)
    j_real, j_dual = _dual_right_jacobian_apply(phi, rho, phidd, rhodd)
    nl_real, nl_dual = acceleration_term(phi, phid, rho, rhod)
    wd_b, vd_b = j_real + nl_real, j_dual + nl_dual
    return quat_rotate(q, vd_b + np.cross(w_b, v_b)), quat_rotate(q, wd_b)


class ScrewSpline(SplineMethod):
    name = "screw-spline"
    summary = "C2 rigid-motion spline on dual quaternions (screw coordinates); ScLERP for keys on one screw"
    continuity = 2
    prepare_tables, evaluate_tables = staticmethod(prepare_screw_spline), staticmethod(evaluate_screw_spline)
    derivative_tables = staticmethod(derivative_screw_spline)
