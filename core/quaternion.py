"""Vectorised unit-quaternion maths.

Conventions
-----------
Quaternions are stored **w first**: ``q = (w, x, y, z)``, arrays of shape
(..., 4).  ``q`` and ``-q`` are the same rotation.  Rotation matrices act on
**column vectors** (``v' = R @ v``).  ``quat_multiply(p, q)`` is the Hamilton
product ``p q``: rotate by ``q`` first, then by ``p``.  Angles are radians
unless a name says degrees.
"""
from __future__ import annotations

import numpy as np

from .errors import KeybakeError

__all__ = [
    "check_quat", "quat_multiply", "quat_conjugate", "quat_normalize", "quat_make_continuous",
    "quat_rotate", "matrix_from_quat", "quat_from_matrix", "quat_from_axis_angle",
    "axis_angle_from_quat", "quat_angle", "quat_slerp", "quat_nlerp", "quat_power",
    "IDENTITY_QUAT", "long_way_partner",
]

IDENTITY_QUAT = np.array([1.0, 0.0, 0.0, 0.0])

#: Below this arc (radians on S^3) slerp's sin(uθ)/sin(θ) is replaced by u;
#: within it of π (keys ``q`` and ``-q`` taken the long way) the great circle
#: is the canonical one of :func:`_long_way_partner`.
SLERP_EPS = 1e-12

#: Squared norms in this range are computed without over- or underflow losing
#: digits; outside it a quaternion is first divided by its largest |component|.
_SAFE_NORM2 = (1e-290, 1e290)


def _rescaled(q):
    """``q`` (float64, (..., 4)) and its squared norm, rescaled where that norm over/underflows.

    Scaling by the largest |component| keeps every digit for any finite
    non-zero quaternion (1e-160 and 1e200 alike); the common, safe case costs
    one range check.
    """
    n2 = np.einsum("...i,...i->...", q, q)
    unsafe = ~((n2 >= _SAFE_NORM2[0]) & (n2 <= _SAFE_NORM2[1]))
    if np.any(unsafe):
        big = np.abs(q).max(axis=-1, keepdims=True)
        ok = unsafe[..., None] & (big > 0) & np.isfinite(big)
        q = np.where(ok, q / np.where(ok, big, 1.0), q)
        n2 = np.einsum("...i,...i->...", q, q)
    return q, n2


def _checked_rescaled(q):
    q, n2 = _rescaled(np.asarray(q, dtype=np.float64))
    if not np.all((n2 > 0) & np.isfinite(n2)):
        raise KeybakeError("expected a non-zero quaternion, got one of zero length")
    return q, n2


def check_quat(q, *, name: str = "q") -> np.ndarray:
    """Validate ``q`` as shape (..., 4) finite floats; return it as float64."""
    q = np.asarray(q, dtype=np.float64)
    if q.ndim == 0 or q.shape[-1] != 4:
        raise KeybakeError(f"{name}: expected shape (..., 4), got {q.shape}")
    if not np.all(np.isfinite(q)):
        raise KeybakeError(f"{name}: expected finite numbers, got NaN or Inf")
    return q


def quat_multiply(p, q) -> np.ndarray:
    """Hamilton product ``p q``.

    Parameters
    ----------
    p, q : array_like, shape (..., 4)
        w-first quaternions; broadcast against each other.

    Returns
    -------
    ndarray, shape (..., 4)
    """
    p = np.asarray(p, dtype=np.float64)
    q = np.asarray(q, dtype=np.float64)
    pw, px, py, pz = np.moveaxis(p, -1, 0)
    qw, qx, qy, qz = np.moveaxis(q, -1, 0)
    return np.stack(
        [
            pw * qw - px * qx - py * qy - pz * qz,
            pw * qx + px * qw + py * qz - pz * qy,
            pw * qy - px * qz + py * qw + pz * qx,
            pw * qz + px * qy - py * qx + pz * qw,
        ],
        axis=-1,
    )


def quat_conjugate(q) -> np.ndarray:
    """``(w, -x, -y, -z)``; the inverse of a unit quaternion. Shape (..., 4)."""
    q = np.asarray(q, dtype=np.float64)
    return q * np.array([1.0, -1.0, -1.0, -1.0])


def quat_normalize(q) -> np.ndarray:
    """Scale ``q`` (shape (..., 4)) to unit norm.

    Any finite non-zero quaternion works, however large or small (|q| of
    1e300 or 1e-300): it is divided by its largest |component| first where
    the plain norm would over- or underflow.

    Raises
    ------
    KeybakeError
        If a quaternion has zero (or non-finite) length.
    """
    q, n2 = _checked_rescaled(q)
    return q / np.sqrt(n2)[..., None]


def quat_make_continuous(q, *, axis: int = 0, inplace: bool = False) -> np.ndarray:
    """Flip signs along ``axis`` so consecutive quaternions have ``q[i]·q[i+1] >= 0``.

    Parameters
    ----------
    q : array_like, shape (..., n, ..., 4)
        Sequences of quaternions along ``axis``; other axes are independent.
    axis : int, keyword-only
        The sequence axis (not the last one).
    inplace : bool, keyword-only
        Flip ``q`` itself (a float64 ndarray) instead of a copy.

    Returns
    -------
    ndarray, same shape
        The same rotations, sign-continuous; the first of each sequence is
        unchanged.
    """
    out = q if inplace else np.array(q, dtype=np.float64)
    seq = np.moveaxis(out, axis, 0)
    if seq.shape[0] < 2:
        return out
    dots = np.einsum("...i,...i->...", seq[1:], seq[:-1])
    negative = dots < 0
    if not negative.any():  # the common case for baked output: nothing to flip
        return out
    flips = np.cumprod(np.where(negative, -1.0, 1.0), axis=0)
    seq[1:] *= flips[..., None]
    return out


def quat_rotate(q, v) -> np.ndarray:
    """Rotate vectors ``v`` (shape (..., 3)) by unit quaternions ``q`` (..., 4)."""
    q = np.asarray(q, dtype=np.float64)
    v = np.asarray(v, dtype=np.float64)
    w = q[..., :1]
    u = q[..., 1:]
    t = 2.0 * np.cross(u, v)
    return v + w * t + np.cross(u, t)


def matrix_from_quat(q) -> np.ndarray:
    """Rotation matrices (column-vector convention) of quaternions.

    Computed in the homogeneous form ``(w² + x² − y² − z²) / |q|²`` … rather
    than ``1 − 2(y² + z²)``, so axis-aligned quarter and half turns (equal or
    zero components, e.g. ``(1, 0, 0, 1)`` or ``(√½, 0, 0, √½)``) give exact
    0 and ±1 entries, and no separate normalisation (square root) is needed.

    Parameters
    ----------
    q : array_like, shape (..., 4)
        w first; any finite non-zero quaternion, however large or small (it is
        rescaled by its largest |component| where |q|² would over/underflow).

    Returns
    -------
    ndarray, shape (..., 3, 3)

    Raises
    ------
    KeybakeError
        If a quaternion is zero or not finite.
    """
    q, n2 = _checked_rescaled(q)
    w, x, y, z = np.moveaxis(q, -1, 0)
    ww, xx, yy, zz = w * w, x * x, y * y, z * z
    xy, xz, yz = x * y, x * z, y * z
    wx, wy, wz = w * x, w * y, w * z
    inv = 1.0 / n2
    two = 2.0 * inv
    # pairs summed before the difference: equal magnitudes cancel exactly
    m = np.stack(
        [
            ((ww + xx) - (yy + zz)) * inv, (xy - wz) * two, (xz + wy) * two,
            (xy + wz) * two, ((ww + yy) - (xx + zz)) * inv, (yz - wx) * two,
            (xz - wy) * two, (yz + wx) * two, ((ww + zz) - (xx + yy)) * inv,
        ],
        axis=-1,
    )
    return m.reshape(q.shape[:-1] + (3, 3))


def quat_from_matrix(m) -> np.ndarray:
    """Unit quaternions (w first, w >= 0) of rotation matrices.

    Uses the largest of the four diagonal combinations (Shepperd's method), so
    it is accurate for every trace, half turns included.

    Parameters
    ----------
    m : array_like, shape (..., 3, 3)
        Rotation matrices, column-vector convention.

    Returns
    -------
    ndarray, shape (..., 4)
    """
    m = np.asarray(m, dtype=np.float64)
    m00, m11, m22 = m[..., 0, 0], m[..., 1, 1], m[..., 2, 2]
    # 4*w^2, 4*x^2, 4*y^2, 4*z^2 (up to the matrix's orthogonality)
    cand = np.stack([1 + m00 + m11 + m22, 1 + m00 - m11 - m22, 1 - m00 + m11 - m22, 1 - m00 - m11 + m22], -1)
    best = np.argmax(cand, axis=-1)
    s = np.sqrt(np.maximum(np.take_along_axis(cand, best[..., None], -1)[..., 0], 1e-300)) * 2.0  # 4*|component|
    d21, d02, d10 = m[..., 2, 1] - m[..., 1, 2], m[..., 0, 2] - m[..., 2, 0], m[..., 1, 0] - m[..., 0, 1]
    s01, s02, s12 = m[..., 0, 1] + m[..., 1, 0], m[..., 0, 2] + m[..., 2, 0], m[..., 1, 2] + m[..., 2, 1]
    q = np.stack(
        [
            np.stack([s / 4, d21 / s, d02 / s, d10 / s], -1),
            np.stack([d21 / s, s / 4, s01 / s, s02 / s], -1),
            np.stack([d02 / s, s01 / s, s / 4, s12 / s], -1),
            np.stack([d10 / s, s02 / s, s12 / s, s / 4], -1),
        ],
        -2,
    )
    q = np.take_along_axis(q, best[..., None, None], -2)[..., 0, :]
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    return np.where(q[..., :1] < 0, -q, q)


def quat_from_axis_angle(axis, angle) -> np.ndarray:
    """Quaternions rotating by ``angle`` (radians) about ``axis``.

    Parameters
    ----------
    axis : array_like, shape (..., 3)
        Non-zero axes; normalised here.
    angle : array_like, shape (...)

    Returns
    -------
    ndarray, shape (..., 4)
    """
    axis = np.asarray(axis, dtype=np.float64)
    angle = np.asarray(angle, dtype=np.float64)
    # scale by the largest component first: axes like (1e300, 0, 0) or
    # (1e-300, 0, 0) are fine directions whose plain norm over/underflows
    big = np.abs(axis).max(axis=-1, keepdims=True)
    if not np.all(big > 0):
        raise KeybakeError("axis: expected a non-zero axis, got a zero vector")
    axis = axis / big
    norm = np.linalg.norm(axis, axis=-1, keepdims=True)
    half = 0.5 * angle[..., None]
    return np.concatenate([np.cos(half), np.sin(half) * axis / norm], axis=-1)


def axis_angle_from_quat(q):
    """Axis (shape (..., 3), unit) and angle (shape (...), radians in [0, π]).

    The shorter of ``q`` / ``-q`` is used.  The identity gives axis (1, 0, 0).
    Any finite non-zero ``q`` works (it is rescaled, not normalised: the
    angle ``2·atan2(|v|, w)`` does not depend on the length).
    """
    q, _ = _checked_rescaled(q)
    q = np.where(q[..., :1] < 0, -q, q)
    v = q[..., 1:]
    s = np.linalg.norm(v, axis=-1)
    angle = 2.0 * np.arctan2(s, q[..., 0])
    safe = np.where(s > 0, s, 1.0)[..., None]
    axis = np.where((s > 0)[..., None], v / safe, np.array([1.0, 0.0, 0.0]))
    return axis, angle


def quat_angle(p, q) -> np.ndarray:
    """Rotation angle (radians, [0, π]) taking ``p`` to ``q``; shapes (..., 4).

    Computed as ``4·atan2(|p − q|, |p + q|)`` on the nearer sign, which is
    accurate for tiny and for near-half-turn differences alike.
    """
    p = np.asarray(p, dtype=np.float64)
    q = np.asarray(q, dtype=np.float64)
    q = np.where(np.sum(p * q, axis=-1, keepdims=True) < 0, -q, q)
    return 4.0 * np.arctan2(np.linalg.norm(p - q, axis=-1), np.linalg.norm(p + q, axis=-1))


def _arc(q0, q1):
    """Angle on S^3 between unit quaternions (not the rotation angle)."""
    return 2.0 * np.arctan2(np.linalg.norm(q1 - q0, axis=-1), np.linalg.norm(q1 + q0, axis=-1))


def long_way_partner(q0) -> np.ndarray:
    """The unit quaternion a quarter arc from ``q0`` along q0's own axis; shape (..., 4).

    For ``q0 = (cos a, sin a · n)`` as written (n = v/|v|, a in [0, π]) it is ``(−sin a, cos a · n)``, so
    ``cos φ · q0 + sin φ · partner = q0 · exp(φ n)``: a turn by ``2φ`` about
    n, q0's own rotation axis (x for the identity).  This fixes the great
    circle from ``q`` to ``−q``, which the two endpoints alone leave open.
    """
    q0 = np.asarray(q0, dtype=np.float64)
    v = q0[..., 1:]
    s = np.linalg.norm(v, axis=-1, keepdims=True)
    n = np.where(s > 0, v / np.where(s > 0, s, 1.0), np.array([1.0, 0.0, 0.0]))
    return np.concatenate([-s, q0[..., :1] * n], axis=-1)


def quat_slerp(q0, q1, u, *, shortest_path: bool = True) -> np.ndarray:
    """Spherical linear interpolation, constant angular speed.

    Parameters
    ----------
    q0, q1 : array_like, shape (..., 4)
        Unit quaternions, w first.
    u : array_like, shape (...)
        Parameter; 0 gives ``q0``, 1 gives ``q1`` (or ``-q1`` on the short way).
    shortest_path : bool, keyword-only
        Negate ``q1`` where ``q0·q1 < 0`` so the arc is the short one.

    Returns
    -------
    ndarray, shape (..., 4)
        Unit quaternions.  Tiny arcs fall back to nlerp; keys a half turn apart
        (``q0·q1 = 0``) give a valid constant-speed half turn.  From ``q`` to
        ``−q`` with ``shortest_path=False`` (an arc of π on S^3, within
        :data:`SLERP_EPS`) the motion is a full 360° turn about q0's own
        rotation axis (x for the identity): ``q0 · exp(uπ n)``, see
        :func:`long_way_partner`; u = ½ is the half turn about that axis.
    """
    q0 = np.asarray(q0, dtype=np.float64)
    q1 = np.asarray(q1, dtype=np.float64)
    u = np.asarray(u, dtype=np.float64)[..., None]
    if shortest_path:
        q1 = np.where(np.sum(q0 * q1, axis=-1, keepdims=True) < 0, -q1, q1)
    theta = _arc(q0, q1)[..., None]
    sin_theta = np.sin(theta)
    small = theta < SLERP_EPS
    opposite = theta > np.pi - SLERP_EPS  # only when q0·q1 < 0 is kept
    safe = np.where(small | opposite, 1.0, sin_theta)
    w0 = np.where(small, 1.0 - u, np.sin((1.0 - u) * theta) / safe)
    w1 = np.where(small, u, np.sin(u * theta) / safe)
    out = w0 * q0 + w1 * q1
    if np.any(opposite):
        full = np.cos(u * np.pi) * q0 + np.sin(u * np.pi) * long_way_partner(q0)
        out = np.where(opposite, full, out)
    return out / np.linalg.norm(out, axis=-1, keepdims=True)


def quat_nlerp(q0, q1, u, *, shortest_path: bool = True) -> np.ndarray:
    """Normalised linear interpolation (same arguments as :func:`quat_slerp`).

    With the sign flip the chord never meets the origin.  Without it
    (``shortest_path=False``) the chord from ``q`` to ``−q`` passes through
    it: every normalised point of that chord is ``±q``, the same rotation, so
    nlerp holds q's rotation and returns ``q0`` itself at the crossing
    (u = ½) instead of 0/0.
    """
    q0 = np.asarray(q0, dtype=np.float64)
    q1 = np.asarray(q1, dtype=np.float64)
    u = np.asarray(u, dtype=np.float64)[..., None]
    if shortest_path:
        q1 = np.where(np.sum(q0 * q1, axis=-1, keepdims=True) < 0, -q1, q1)
    out = (1.0 - u) * q0 + u * q1
    norm = np.linalg.norm(out, axis=-1, keepdims=True)
    through_zero = norm == 0
    if np.any(through_zero):
        out, norm = np.where(through_zero, q0, out), np.where(through_zero, 1.0, norm)
    return out / norm


def quat_power(q, u) -> np.ndarray:
    """``q**u`` for unit quaternions (shape (..., 4)) on the short arc: slerp from identity."""
    q = np.asarray(q, dtype=np.float64)
    return quat_slerp(np.broadcast_to(IDENTITY_QUAT, q.shape), q, u)
