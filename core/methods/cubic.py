"""``cubic``: C2 rotation spline (scipy's RotationSpline construction) and
C2 not-a-knot cubic splines of translation and scale (scipy's CubicSpline).

Rotation (Mayorov's "smooth attitude interpolation", the construction of
``scipy.spatial.transform.RotationSpline``): on interval i (keys i, i+1,
length h_i) the rotation is ``R(t) = R_i · exp(φ_i(τ))``, τ = t − t_i, with
the rotation vector a cubic ``φ_i(τ) = c1 τ + c2 τ² + c3 τ³`` that starts at 0
with body angular rate ω_i and ends at ``r_i = log(R_i⁻¹ R_{i+1})`` with body
angular rate ω_{i+1} (so ``φ̇_i(h_i) = J_r(r_i)⁻¹ ω_{i+1}``).  Continuity of the
angular acceleration at every interior key gives a block-tridiagonal system
for the ω, non-linear through ``d/dt J_r``; it is solved by the same fixed-point
iteration as scipy (at most 10 passes, stop when every rate of the track moves
by less than 1e-9·(1 + |ω|)), with scipy's boundary conditions: the end rates
are the end intervals' chords, ``ω_0 = r_0/h_0`` and ``ω_n = r_{n−1}/h_{n−1}``.

All tracks are solved together (:class:`RaggedBlockTridiagonal`); each track
stops iterating on its own criterion, exactly as scipy would for that track.

Everything here is written for dual vectors too (``r + ε r_d``): that is the
screw spline of :mod:`screw_spline`, which reuses :func:`spline_rates`.
"""
from __future__ import annotations

import numpy as np

from ..quaternion import quat_conjugate, quat_multiply, quat_rotate
from .base import Scratch
from .spline_method import SplineMethod
from .spline_sampling import evaluate_u_tables, u_tables
from .spline_support import (
    RaggedBlockTridiagonal, acceleration_term, apply_right_jacobian, horner_derivative, interval_lengths,
    jacobian_coefficients, not_a_knot_coefficients, quat_from_rotvec, right_jacobian, right_jacobian_inverse,
    rotvec_from_quat, track_of_key,
)

__all__ = ["spline_rates", "rotation_coefficients", "prepare_cubic", "evaluate_cubic", "derivative_cubic",
           "MAX_ITER", "TOL"]

#: scipy RotationSpline's iteration limits (kept so that scipy is the oracle).
MAX_ITER = 10
TOL = 1e-9
#: Newton's method (for tracks where scipy's passes do not converge, and the screw spline).
NEWTON_MAX_ITER = 30
NEWTON_TOL = 1e-12


def _mv(m, v):
    return np.einsum("nij,nj->ni", m, v)


def _dual_mv(m, md, v, vd):
    """``(m + ε md)(v + ε vd)``; None dual parts are zero."""
    real = _mv(m, v)
    if md is None and vd is None:
        return real, None
    dual = np.zeros_like(real)
    if md is not None:
        dual += _mv(md, v)
    if vd is not None:
        dual += _mv(m, vd)
    return real, dual


def spline_rates(r, r_d, dt, valid, offsets, *, newton=False, max_iter=MAX_ITER, tol=TOL):
    """Body angular rates at every key of the C2 rotation spline (dual if ``r_d``).

    Parameters
    ----------
    r, r_d : ndarray, shape (K, 3)
        Rotation vector ``log(R_i⁻¹ R_{i+1})`` of each interval (zero on dummy
        intervals); ``r_d`` its dual part or None.
    dt, valid : ndarray, shape (K,)
        Interval lengths and the mask of real intervals (:func:`interval_lengths`).
    offsets : ndarray, shape (tracks + 1,)
    newton : bool
        False: scipy's fixed-point passes (``x ← M⁻¹(b0 − a(x))``, at most
        ``max_iter``, scipy's own stopping test, scipy's last pass kept when
        the test is not met), so scipy is the oracle; a track whose passes
        diverge (scipy returns rates of 1e145 or NaN there) is solved by
        Newton's method instead, from the same start.  True: Newton's method for every
        track.  The dual part, linear in the dual rates, then takes one
        solve with the Newton matrix (so ``r_d`` needs ``newton=True``).

    Returns
    -------
    w, w_d : ndarray, shape (K, 3)
        ω at each key (w_d None for real input).
    failed : ndarray of int
        Tracks where neither method converged to finite rates (near-half-turn
        steps at very uneven times); their interior rates are the C1
        estimate ``(r_{k−1} + r_k)/(h_{k−1} + h_k)``.
    """
    dual = r_d is not None
    K = len(r)
    safe = np.where(valid, dt, 1.0)
    chord = r / safe[:, None]
    chord_d = r_d / safe[:, None] if dual else None
    w = np.zeros((K, 3))
    w[1:] = chord[:-1]  # scipy's start: each key takes the chord of the interval before it
    first = offsets[:-1][np.diff(offsets) > 0]
    w[first] = chord[first]
    w_d = None
    if dual:
        w_d = np.zeros((K, 3))
        w_d[1:] = chord_d[:-1]
        w_d[first] = chord_d[first]
    key_track = track_of_key(offsets)
    lo = offsets[:-1][key_track]
    hi = offsets[1:][key_track] - 1
    k = np.arange(K)
    rows = np.flatnonzero((k > lo) & (k < hi))
    if len(rows) == 0:
        return w, w_d, np.zeros(0, np.intp)
    L, R = rows - 1, rows
    hL, hR = dt[L], dt[R]
    JL, JL_d = right_jacobian(r[L], r_d[L] if dual else None)
    AR, AR_d = right_jacobian_inverse(r[R], r_d[R] if dual else None)
    AL, AL_d = right_jacobian_inverse(r[L], r_d[L] if dual else None)
    lower = 2.0 * JL / hL[:, None, None]
    upper = 2.0 * AR / hR[:, None, None]
    lower_d = 2.0 * JL_d / hL[:, None, None] if dual else None
    upper_d = 2.0 * AR_d / hR[:, None, None] if dual else None
    diag = (4.0 * (1.0 / hL + 1.0 / hR))[:, None, None] * np.eye(3)
    b0 = 6.0 * (r[L] / (hL ** 2)[:, None] + r[R] / (hR ** 2)[:, None])
    b0_d = 6.0 * (r_d[L] / (hL ** 2)[:, None] + r_d[R] / (hR ** 2)[:, None]) if dual else None
    at_first, at_last = L == lo[rows], R + 1 == hi[rows]
    for mask, m, md, src in ((at_first, lower, lower_d, L), (at_last, upper, upper_d, R + 1)):
        if mask.any():  # the known end rates move to the right-hand side
            real, d = _dual_mv(m[mask], None if md is None else md[mask], w[src[mask]],
                               None if w_d is None else w_d[src[mask]])
            b0[mask] -= real
            if dual:
                b0_d[mask] -= d
    row_track = key_track[rows]
    seg = np.flatnonzero(np.r_[True, row_track[1:] != row_track[:-1]])
    seg_len = np.diff(np.r_[seg, len(rows)])
    local = np.r_[0, np.cumsum(seg_len)[:-1]]
    x = w[rows].copy()
    rL = r[L]
    co = jacobian_coefficients(np.einsum("ij,ij->i", rL, rL), 2)
    start = x.copy()
    with np.errstate(all="ignore"):  # a diverging track is detected below, not warned about here
        active = np.ones(len(seg), bool)
        if not newton:
            system = RaggedBlockTridiagonal(lower, diag, upper, local, seg_len)
            active = _fixed_point(system, AL, rL, co, b0, x, seg, seg_len, max_iter, tol)
            redo = np.repeat(active, seg_len)
            x[redo] = start[redo]
        if newton or active.any():
            system, converged = _newton(lower, diag, upper, local, seg_len, AL, rL, co, b0, x, seg, active,
                                        NEWTON_MAX_ITER, NEWTON_TOL)
            active &= ~converged
    ok = ~active & np.logical_and.reduceat(np.isfinite(x).all(axis=1), seg)
    x_d = None
    if dual:  # the dual part of the system is linear in the dual rates: one solve with the Newton matrix
        rd = _mv(AL, x)
        g = _mv(AL_d, x)
        nl_d = acceleration_term(rL, rd, r_d[L], g, co=co)[1]
        rhs = system.matvec_offdiagonal(lower_d, upper_d, x[:, :, None])[:, :, 0] - b0_d + nl_d
        x_d = -system.solve(rhs[:, :, None])[:, :, 0]
        ok &= np.logical_and.reduceat(np.isfinite(x_d).all(axis=1), seg)
    failed = np.repeat(~ok, seg_len)
    if failed.any():
        x[failed] = ((r[L] + r[R]) / (hL + hR)[:, None])[failed]
        if dual:
            x_d[failed] = ((r_d[L] + r_d[R]) / (hL + hR)[:, None])[failed]
    w[rows] = x
    if dual:
        w_d[rows] = x_d
    return w, w_d, np.unique(row_track[failed])


def _fixed_point(system, AL, rL, co, b0, x, seg, seg_len, max_iter, tol):
    """scipy's passes ``x ← M⁻¹(b0 − a(x))``, each track stopping on its own test; updates ``x``.

    Returns the (tracks,) mask of tracks whose passes diverged: the last
    update is larger than the first, or a rate is non-finite.  A track that
    merely has not met the 1e-9 test after ``max_iter`` passes keeps its last
    pass, as scipy does.
    """
    active = np.ones(len(seg), bool)
    first_step = last_step = None
    for _ in range(max_iter):
        xn = system.solve((b0 - acceleration_term(rL, _mv(AL, x), co=co)[0])[:, :, None])[:, :, 0]
        delta = np.abs(xn - x)
        bad = ~np.all(delta < tol * (1.0 + np.abs(xn)), axis=1)  # NaN counts as not converged
        step = np.maximum.reduceat(np.where(np.isfinite(delta), delta, np.inf).max(axis=1), seg)
        first_step = step if first_step is None else first_step
        last_step = np.where(active, step, last_step if last_step is not None else step)
        live = np.repeat(active, seg_len)
        x[live] = xn[live]
        active &= np.logical_or.reduceat(bad, seg)
        if not active.any():
            break
    finite = np.logical_and.reduceat(np.isfinite(x).all(axis=1), seg)
    return (active & (last_step > first_step)) | ~finite


def _acceleration_jacobian(rL, AL, x, co):
    """(n, 3, 3) derivative of ``a(x) = acceleration_term(r, A x)`` in x.

    ``a`` is a quadratic form in ``v = A x``, so its derivative along e is
    exactly ``(a(v + e) − a(v − e))/2`` (e scaled like v for rounding).
    """
    v = _mv(AL, x)
    size = np.maximum(np.linalg.norm(v, axis=1), 1e-300)[:, None]
    cols = []
    for j in range(3):
        e = np.zeros_like(v)
        e[:, j] = size[:, 0]
        cols.append((acceleration_term(rL, v + e, co=co)[0] - acceleration_term(rL, v - e, co=co)[0]) / (2.0 * size))
    return np.stack(cols, axis=2) @ AL


def _newton(lower, diag, upper, local, seg_len, AL, rL, co, b0, x, seg, active, max_iter, tol):
    """Newton's method on ``M x + a(x) − b0 = 0`` (the same block-tridiagonal pattern); updates ``x``.

    Only the ``active`` tracks are updated.  Returns the factored Newton
    matrix at the solution (for the dual part) and the (tracks,) mask of
    tracks that converged.
    """
    active = active.copy()
    done = ~active
    for _ in range(max_iter):
        jac = RaggedBlockTridiagonal(lower, diag + _acceleration_jacobian(rL, AL, x, co), upper, local, seg_len)
        residual = (jac.matvec_offdiagonal(lower, upper, x[:, :, None])[:, :, 0] + _mv(diag, x)
                    + acceleration_term(rL, _mv(AL, x), co=co)[0] - b0)
        step = jac.solve(residual[:, :, None])[:, :, 0]
        live = np.repeat(active, seg_len)
        x[live] -= step[live]
        bad = ~np.all(np.abs(step) < tol * (1.0 + np.abs(x)), axis=1)
        active &= np.logical_or.reduceat(bad, seg)
        if not active.any():
            break
    jac = RaggedBlockTridiagonal(lower, diag + _acceleration_jacobian(rL, AL, x, co), upper, local, seg_len)
    return jac, ~active & ~done


def rotation_coefficients(r, r_d, w, w_d, dt, valid):
    """(c1, c2, c3) each (K, 3) of ``φ_i(τ)`` (and their dual parts, or None)."""
    K = len(r)
    iv = np.flatnonzero(valid)
    A, A_d = right_jacobian_inverse(r[iv], None if r_d is None else r_d[iv])
    end, end_d = _dual_mv(A, A_d, w[iv + 1], None if w_d is None else w_d[iv + 1])
    h = dt[iv][:, None]

    def coeffs(rv, start, e):
        c1, c2, c3 = np.zeros((K, 3)), np.zeros((K, 3)), np.zeros((K, 3))
        c1[iv] = start
        c2[iv] = (3.0 * rv - 2.0 * h * start - h * e) / h ** 2
        c3[iv] = (-2.0 * rv + h * start + h * e) / h ** 3
        return c1, c2, c3

    real = coeffs(r[iv], w[iv], end)
    dual = None if r_d is None else coeffs(r_d[iv], w_d[iv], end_d)
    return real, dual


def interval_rotvecs(rotation, valid):
    """(K, 3) ``log(q_i⁻¹ q_{i+1})`` of each real interval (keys sign-continuous)."""
    K = len(rotation)
    r = np.zeros((K, 3))
    iv = np.flatnonzero(valid)
    rel = quat_multiply(quat_conjugate(rotation[iv]), rotation[iv + 1])
    rel[rel[:, 0] < 0] *= -1.0
    r[iv] = rotvec_from_quat(rel)
    return r


def prepare_cubic(keys) -> dict:
    """Per-interval tables of ``cubic`` for the concatenated :class:`Keys` (see module docstring)."""
    times, rotation, translation, scale, offsets = keys.times, keys.rotation, keys.translation, keys.scale, keys.offsets
    dt, valid = interval_lengths(times, offsets)
    r = interval_rotvecs(rotation, valid)
    w, _, failed = spline_rates(r, None, dt, valid, offsets)
    (c1, c2, c3), _ = rotation_coefficients(r, None, w, None, dt, valid)
    poly = not_a_knot_coefficients(times, np.concatenate([translation, scale], axis=1), offsets)
    q = rotation
    state = dict(q=q, c1=c1, c2=c2, c3=c3, dt=dt, poly=poly, unconverged=failed)
    state["u_tables"] = u_tables(q, (c1, c2, c3), dt, [poly[:, k] for k in range(4)])
    return state


def _rotvec_at(state, i0, tau):
    tc = tau[:, None]
    phi = np.take(state["c3"], i0, axis=0) * tc
    phi += np.take(state["c2"], i0, axis=0)
    phi *= tc
    phi += np.take(state["c1"], i0, axis=0)
    phi *= tc
    return phi


def evaluate_cubic(state, query, out_t, out_r, out_s) -> None:
    """Fill (m, 3/4/3) buffers at samples ``(i0, u)`` (interval i0, parameter u in [0, 1])."""
    evaluate_u_tables(state["u_tables"], query.i0, query.u, out_r, [out_t, out_s], state.setdefault("scratch", Scratch()))


def derivative_cubic(state, query, order: int):
    """Linear (m, 3) and parent-frame angular (m, 3) velocity (order 1) or acceleration (order 2), per time code.

    scipy's ``RotationSpline(t, order)`` reports the body-frame rate; the
    parent-frame one is that rotated by the sample's rotation R(t)
    (``ω_parent = R ω_body``, and likewise for the acceleration because
    ``d/dt(R ω_b) = R(ω_b × ω_b + ω̇_b) = R ω̇_b``).
    """
    i0, u = query.i0, query.u
    tau = u * np.take(state["dt"], i0)
    poly = np.take(state["poly"], i0, axis=0)
    linear = horner_derivative(poly, tau, order)[:, :3]
    phi = _rotvec_at(state, i0, tau)
    c1, c2, c3 = (np.take(state[n], i0, axis=0) for n in ("c1", "c2", "c3"))
    tc = tau[:, None]
    phid = (3.0 * c3 * tc + 2.0 * c2) * tc + c1
    q0 = np.take(state["q"], i0, axis=0)
    if order == 1:  # R_i exp(φ) J_r(φ) φ̇ = R_i J_l(φ) φ̇
        return linear, quat_rotate(q0, apply_right_jacobian(phi, phid, left=True))
    phidd = 6.0 * c3 * tc + 2.0 * c2
    body = apply_right_jacobian(phi, phidd) + acceleration_term(phi, phid)[0]
    q = quat_multiply(q0, quat_from_rotvec(phi))
    return linear, quat_rotate(q, body)


class Cubic(SplineMethod):
    name = "cubic"
    summary = "C2 splines: scipy's RotationSpline for rotation, not-a-knot cubic for translation and scale"
    continuity = 2
    prepare_tables, evaluate_tables = staticmethod(prepare_cubic), staticmethod(evaluate_cubic)
    derivative_tables = staticmethod(derivative_cubic)
