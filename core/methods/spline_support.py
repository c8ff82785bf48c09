"""Shared machinery of the spline methods (cubic, squad, screw-spline).

* :func:`c_functions` — the entire functions ``C_n(s) = Σ_k (−s)^k / (2k+n)!``
  of ``s = θ²`` (``C_0 = cos θ``, ``C_1 = sin θ/θ``, ``C_2 = (1 − cos θ)/θ²``,
  ``C_3 = (θ − sin θ)/θ³``) evaluated without cancellation, from which every
  coefficient of the SO(3) Jacobians and their derivatives follows via
  ``dC_n/ds = (n C_{n+2} − C_{n+1}) / 2``.
* :class:`RaggedBlockTridiagonal` — many independent block-tridiagonal
  systems (one per track, different sizes) factored and solved together:
  one Python step per row index, vectorised over all tracks.
* :func:`not_a_knot_coefficients` — C2 cubic splines with scipy's
  ``CubicSpline(bc_type="not-a-knot")`` conditions (a parabola for 3 keys,
  a line for 2), for every track and channel at once.
* Dual vectors: a pair ``(a, b)`` of (n, 3) arrays, ``a + ε b`` with ε² = 0;
  ``b`` may be None (a real vector).  Functions of dual arguments return dual
  results; see docs/methods-splines.md for why this turns the rotation
  spline into a rigid-motion (screw) spline.

Keys are concatenated over tracks: track j owns keys ``offsets[j]:offsets[j+1]``;
"interval i" runs from key i to key i+1 of the same track (the last key of a
track owns a zero-length dummy interval, so every table has one row per key).
"""
from __future__ import annotations

import math

import numpy as np

__all__ = [
    "c_functions", "jacobian_coefficients", "RaggedBlockTridiagonal", "not_a_knot_coefficients",
    "interval_lengths", "track_of_key", "rotvec_from_quat", "quat_from_rotvec", "skew",
    "right_jacobian", "right_jacobian_inverse", "apply_right_jacobian", "acceleration_term",
    "cubic_hermite_coefficients", "horner_derivative",
]

#: Below s = θ² < SERIES_BELOW the C_n use their Taylor series (16 terms: error < 1e-22).
SERIES_BELOW = 4.0
_TERMS = 16


def c_functions(s, n_max: int = 7) -> list:
    """``[C_0(s), …, C_{n_max}(s)]``, each shaped like ``s`` (s >= 0)."""
    s = np.asarray(s, dtype=np.float64)
    out = [np.empty_like(s) for _ in range(n_max + 1)]
    small = s < SERIES_BELOW
    if small.any():
        ss = s[small]
        for n in range(n_max + 1):
            acc = np.zeros_like(ss)
            for k in range(_TERMS - 1, -1, -1):  # Horner in s
                acc = acc * ss + (-1.0) ** k / math.factorial(2 * k + n)
            out[n][small] = acc
    big = ~small
    if big.any():
        sb = s[big]
        theta = np.sqrt(sb)
        ladder = [np.cos(theta), np.sin(theta) / theta]
        for n in range(2, n_max + 1):  # C_n = (1/(n-2)! − C_{n−2}) / s, benign for s >= 4
            ladder.append((1.0 / math.factorial(n - 2) - ladder[n - 2]) / sb)
        for n in range(n_max + 1):
            out[n][big] = ladder[n]
    return out


def jacobian_coefficients(s, order: int = 1) -> dict:
    """Coefficients of the SO(3) Jacobians as functions of ``s = θ²``.

    ``J_r(φ) = I − α[φ]× + β[φ]×²``, ``J_r(φ)⁻¹ = I + ½[φ]× + γ[φ]×²`` with
    ``α = C_2``, ``β = C_3``, ``γ = (C_3 − 2C_4)/(2C_2)``; ``order`` 1 adds the
    s-derivatives ``α', β', γ'`` and order 2 also ``α'', β''``.
    """
    c = c_functions(s, 7)
    a, b = c[2], c[3]
    num, den = c[3] - 2.0 * c[4], 2.0 * c[2]
    out = dict(alpha=a, beta=b, gamma=num / den)
    if order >= 1:
        out["alpha1"] = 0.5 * (2.0 * c[4] - c[3])
        out["beta1"] = 0.5 * (3.0 * c[5] - c[4])
        num1 = 2.5 * c[5] - 0.5 * c[4] - 4.0 * c[6]
        den1 = 2.0 * c[4] - c[3]
        out["gamma1"] = (num1 * den - num * den1) / den ** 2
    if order >= 2:
        out["alpha2"] = 2.0 * c[6] - 1.25 * c[5] + 0.25 * c[4]
        out["beta2"] = 3.75 * c[7] - 1.75 * c[6] + 0.25 * c[5]
    return out


# -- small vector algebra, real and dual --------------------------------------

def _dot(a, b):
    return np.einsum("ij,ij->i", a, b)


def skew(v) -> np.ndarray:
    """(n, 3, 3) cross-product matrices ``[v]×`` of (n, 3) vectors."""
    m = np.zeros(v.shape[:-1] + (3, 3))
    m[..., 0, 1], m[..., 0, 2] = -v[..., 2], v[..., 1]
    m[..., 1, 0], m[..., 1, 2] = v[..., 2], -v[..., 0]
    m[..., 2, 0], m[..., 2, 1] = -v[..., 1], v[..., 0]
    return m


def _jac_matrix(phi, phi_d, lin: float, lin_name: str | None, quad_name: str, sign: float):
    """``I + sign·lin[φ] + q(s)[φ]²`` (and its dual part) for the Jacobians below."""
    s = _dot(phi, phi)
    co = jacobian_coefficients(s, 1 if phi_d is not None else 0)
    lin_c = lin if lin_name is None else sign * co[lin_name]
    quad = co[quad_name]
    k = skew(phi)
    k2 = k @ k
    lin_c = np.broadcast_to(lin_c, s.shape)
    m = np.eye(3) + lin_c[:, None, None] * k + quad[:, None, None] * k2
    if phi_d is None:
        return m, None
    sd = 2.0 * _dot(phi, phi_d)
    kd = skew(phi_d)
    lin_d = 0.0 if lin_name is None else sign * co[lin_name + "1"] * sd
    md = (lin_c[:, None, None] * kd + np.asarray(lin_d)[..., None, None] * k
          + quad[:, None, None] * (k @ kd + kd @ k) + (co[quad_name + "1"] * sd)[:, None, None] * k2)
    return m, md


def right_jacobian(phi, phi_d=None):
    """``J_r(φ)`` (n, 3, 3): rotation-vector rate -> body angular rate; dual part if ``phi_d``."""
    return _jac_matrix(phi, phi_d, 0.0, "alpha", "beta", -1.0)


def right_jacobian_inverse(phi, phi_d=None):
    """``J_r(φ)⁻¹`` (n, 3, 3): body angular rate -> rotation-vector rate; dual part if ``phi_d``."""
    return _jac_matrix(phi, phi_d, 0.5, None, "gamma", 1.0)


def apply_right_jacobian(phi, v, left: bool = False):
    """``J_r(φ) v`` (or ``J_l(φ) v = J_r(−φ) v`` with ``left``) for (n, 3) arrays, real only."""
    co = jacobian_coefficients(_dot(phi, phi), 0)
    c = np.cross(phi, v)
    sign = 1.0 if left else -1.0
    return v + sign * co["alpha"][:, None] * c + co["beta"][:, None] * np.cross(phi, c)


def acceleration_term(phi, phid, phi_d=None, phid_d=None, co=None):
    """``d/dt J_r(φ)`` applied to ``φ̇``: the part of the body angular acceleration
    quadratic in ``φ̇``, ``−2α' (φ·φ̇) φ×φ̇ + 2β' (φ·φ̇) φ×(φ×φ̇) + β φ̇×(φ×φ̇)``.

    With dual parts ``phi_d``, ``phid_d`` returns ``(real, dual)``, else ``(real, None)``.
    ``co``: ``jacobian_coefficients(φ·φ, 2)`` when the caller already has them.
    """
    if co is None:
        co = jacobian_coefficients(_dot(phi, phi), 2 if phi_d is not None else 1)
    dp = _dot(phi, phid)[:, None]
    cp = np.cross(phi, phid)
    ccp = np.cross(phi, cp)
    dccp = np.cross(phid, cp)
    k1, k2, k3 = -2.0 * co["alpha1"][:, None], 2.0 * co["beta1"][:, None], co["beta"][:, None]
    real = dp * (k1 * cp + k2 * ccp) + k3 * dccp
    if phi_d is None:
        return real, None
    sd = (2.0 * _dot(phi, phi_d))[:, None]
    dp_d = (_dot(phi, phid_d) + _dot(phi_d, phid))[:, None]
    cp_d = np.cross(phi, phid_d) + np.cross(phi_d, phid)
    ccp_d = np.cross(phi, cp_d) + np.cross(phi_d, cp)
    dccp_d = np.cross(phid, cp_d) + np.cross(phid_d, cp)
    k1_d, k2_d, k3_d = -2.0 * co["alpha2"][:, None] * sd, 2.0 * co["beta2"][:, None] * sd, co["beta1"][:, None] * sd
    dual = (dp_d * (k1 * cp + k2 * ccp) + dp * (k1_d * cp + k1 * cp_d + k2_d * ccp + k2 * ccp_d)
            + k3_d * dccp + k3 * dccp_d)
    return real, dual


def rotvec_from_quat(q) -> np.ndarray:
    """Rotation vectors (n, 3) of unit quaternions (n, 4) with ``w >= 0`` (the short way)."""
    v = q[:, 1:]
    s = np.linalg.norm(v, axis=1)
    angle = 2.0 * np.arctan2(s, q[:, 0])
    w = q[:, 0]
    scale = np.where(s > 0, angle / np.where(s > 0, s, 1.0), 2.0 / np.where(w > 0, w, 1.0))
    return v * scale[:, None]


def quat_from_rotvec(phi) -> np.ndarray:
    """Unit quaternions (n, 4) ``exp(φ/2)`` of rotation vectors (n, 3)."""
    theta = np.sqrt(_dot(phi, phi))
    out = np.empty((len(phi), 4))
    out[:, 0] = np.cos(0.5 * theta)
    out[:, 1:] = phi * (0.5 * np.sinc(theta / (2.0 * np.pi)))[:, None]  # sin(θ/2)/θ without 0/0
    return out


# -- keys, tracks, intervals --------------------------------------------------

def track_of_key(offsets) -> np.ndarray:
    """(K,) the track index owning each key."""
    counts = np.diff(offsets)
    return np.repeat(np.arange(len(counts)), counts)


def interval_lengths(times, offsets):
    """``dt`` (K,) of interval i (key i to i+1; 0 at each track's last key) and the mask of real intervals."""
    K = len(times)
    valid = np.ones(K, bool)
    last = offsets[1:] - 1
    valid[last[last >= 0]] = False
    dt = np.zeros(K)
    dt[:-1] = np.diff(times)
    dt[~valid] = 0.0
    return dt, valid


def _block_inverse(d):
    """(n, 3, 3) inverses; a singular block (keys ~1e-18 apart, a degenerate Newton step) gets its
    pseudo-inverse instead, so that one track's iteration fails to converge (and falls back, with a
    warning) rather than every track of the solve raising."""
    try:
        return np.linalg.inv(d)
    except np.linalg.LinAlgError:
        return np.linalg.pinv(d)


class RaggedBlockTridiagonal:
    """Independent block-tridiagonal systems, one per track, factored together.

    Rows are concatenated; system j owns rows ``starts[j]:starts[j]+sizes[j]``.
    ``lower[r]`` multiplies row r−1 (ignored on a system's first row),
    ``upper[r]`` row r+1 (ignored on its last row).  Block Thomas algorithm
    (no pivoting: the spline systems are block diagonally dominant) with one
    vectorised step per row index: systems are sorted longest first, so the
    systems still active at step j are a prefix.

    Parameters
    ----------
    lower, diag, upper : ndarray, shape (N, b, b)
    starts, sizes : ndarray of int, shape (systems,)
    """

    def __init__(self, lower, diag, upper, starts, sizes):
        order = np.argsort(-np.asarray(sizes), kind="stable")
        starts, sizes = np.asarray(starts)[order], np.asarray(sizes)[order]
        self.steps = [starts[: int(np.count_nonzero(sizes > j))] + j for j in range(int(sizes.max(initial=0)))]
        self.lower, self.upper = lower, upper
        # per step, contiguous copies of its rows' blocks: a solve then gathers only the right-hand side
        self.step_lower, self.step_inv, self.step_c = [], [], []
        c_prev = None
        for j, rows in enumerate(self.steps):
            lo = lower[rows]
            d = diag[rows] if j == 0 else diag[rows] - lo @ c_prev[: len(rows)]
            inv = _block_inverse(d)
            c_prev = inv @ upper[rows]
            self.step_lower.append(lo)
            self.step_inv.append(inv)
            self.step_c.append(c_prev)

    def solve(self, rhs) -> np.ndarray:
        """Solutions (N, b, k) of right-hand sides (N, b, k)."""
        ys = []
        for j, rows in enumerate(self.steps):
            r = rhs[rows]
            if j:
                r = r - self.step_lower[j] @ ys[-1][: len(rows)]
            ys.append(self.step_inv[j] @ r)
        out = np.empty_like(rhs)
        nxt = None
        for j in range(len(self.steps) - 1, -1, -1):
            y = ys[j]
            if nxt is not None:  # the first len(nxt) systems of this step have a successor row
                y[: len(nxt)] -= self.step_c[j][: len(nxt)] @ nxt
            out[self.steps[j]] = y
            nxt = y
        return out

    def matvec_offdiagonal(self, lower, upper, x) -> np.ndarray:
        """``L x_{r−1} + U x_{r+1}`` per row (N, b, k) for other blocks of the same pattern."""
        out = np.zeros_like(x)
        for j, rows in enumerate(self.steps):
            if j > 0:
                out[rows] += lower[rows] @ x[rows - 1]
            if j + 1 < len(self.steps):
                has = rows[: len(self.steps[j + 1])]
                out[has] += upper[has] @ x[has + 1]
        return out


# -- C2 cubic splines of values (scipy CubicSpline, not-a-knot) ---------------

def cubic_hermite_coefficients(values, slopes, dt, valid) -> np.ndarray:
    """Per-interval polynomial coefficients (K, 4, c): ``v(τ) = c0 + c1 τ + c2 τ² + c3 τ³``.

    ``values``, ``slopes`` (K, c) at the keys; ``dt`` (K,) interval lengths.
    Dummy intervals (``~valid``) are constant at their key.
    """
    K = len(values)
    out = np.zeros((K, 4) + values.shape[1:])
    out[:, 0] = values
    iv = np.flatnonzero(valid)
    h = dt[iv][:, None]
    secant = (values[iv + 1] - values[iv]) / h
    t = (slopes[iv] + slopes[iv + 1] - 2.0 * secant) / h
    out[iv, 1] = slopes[iv]
    out[iv, 2] = (secant - slopes[iv]) / h - t
    out[iv, 3] = t / h
    return out


def not_a_knot_coefficients(times, values, offsets) -> np.ndarray:
    """Coefficients (K, 4, c) of scipy's ``CubicSpline(t, v, bc_type="not-a-knot")`` per track.

    4+ keys: the not-a-knot tridiagonal system for the slopes; 3 keys: the
    parabola through them; 2: the line; 1: the constant.
    """
    K = len(times)
    dt, valid = interval_lengths(times, offsets)
    counts = np.diff(offsets)
    slopes = np.zeros_like(values)
    secant = np.zeros_like(values)
    iv = np.flatnonzero(valid)
    secant[iv] = (values[iv + 1] - values[iv]) / dt[iv][:, None]
    two = offsets[:-1][counts == 2]
    slopes[two], slopes[two + 1] = secant[two], secant[two]
    three = offsets[:-1][counts == 3]
    if len(three):
        h0, h1 = dt[three][:, None], dt[three + 1][:, None]
        mid = (h0 * secant[three + 1] + h1 * secant[three]) / (h0 + h1)
        slopes[three], slopes[three + 1], slopes[three + 2] = 2.0 * secant[three] - mid, mid, 2.0 * secant[three + 1] - mid
    big = np.flatnonzero(counts >= 4)
    if len(big):
        slopes = _not_a_knot_slopes(times, dt, secant, offsets, big, slopes)
    return cubic_hermite_coefficients(values, slopes, dt, valid)


def _not_a_knot_slopes(times, dt, secant, offsets, tracks, slopes):
    starts, sizes = offsets[tracks], np.diff(offsets)[tracks]
    rows = np.concatenate([np.arange(a, a + n) for a, n in zip(starts, sizes)])
    first = np.zeros(len(times), bool)
    last = np.zeros(len(times), bool)
    first[starts], last[starts + sizes - 1] = True, True
    lo, di, up = np.zeros(len(times)), np.zeros(len(times)), np.zeros(len(times))
    rhs = np.zeros_like(secant)
    inner = rows[~first[rows] & ~last[rows]]
    lo[inner], up[inner] = dt[inner], dt[inner - 1]
    di[inner] = 2.0 * (dt[inner - 1] + dt[inner])
    rhs[inner] = 3.0 * (dt[inner][:, None] * secant[inner - 1] + dt[inner - 1][:, None] * secant[inner])
    f, l = starts, starts + sizes - 1
    d0 = times[f + 2] - times[f]
    di[f], up[f] = dt[f + 1], d0
    rhs[f] = ((dt[f] + 2 * d0)[:, None] * dt[f + 1][:, None] * secant[f] + (dt[f] ** 2)[:, None] * secant[f + 1]) / d0[:, None]
    d1 = times[l] - times[l - 2]
    di[l], lo[l] = dt[l - 2], d1
    rhs[l] = ((dt[l - 1] ** 2)[:, None] * secant[l - 2] + ((2 * d1 + dt[l - 1]) * dt[l - 2])[:, None] * secant[l - 1]) / d1[:, None]
    # compact the rows of the systems into 0..N-1 for the solver
    local_starts = np.concatenate([[0], np.cumsum(sizes)[:-1]])
    sys = RaggedBlockTridiagonal(lo[rows][:, None, None], di[rows][:, None, None], up[rows][:, None, None],
                                 local_starts, sizes)
    slopes = slopes.copy()
    slopes[rows] = sys.solve(rhs[rows][:, None, :])[:, 0, :]
    return slopes


# -- polynomial evaluation -----------------------------------------------------

def horner_derivative(coef, tau, order: int) -> np.ndarray:
    """First or second τ-derivative of ``c0 + c1 τ + c2 τ² + c3 τ³`` for gathered coefficients (m, 4, c), τ (m,)."""
    tc = tau[:, None]
    if order == 1:
        return (3.0 * coef[:, 3] * tc + 2.0 * coef[:, 2]) * tc + coef[:, 1]
    return 6.0 * coef[:, 3] * tc + 2.0 * coef[:, 2]


def warn_unconverged(keys, tracks, method: str) -> None:
    """One warning per track whose rotation-spline solve fell back to C1 rates."""
    from ..errors import warn

    for j in tracks:
        label = keys.tracks[j].label if j < len(keys.tracks) else f"track {j}"
        warn(f"method {method!r}: the C2 rotation spline did not converge (keys about a half turn apart at very "
             f"uneven times); expected converging keys, so this track is only C1 at its keys", track=label)
