"""Vectorised unit dual quaternions for rigid motions.

Conventions
-----------
A dual quaternion ``σ = r + ε d`` is stored as shape (..., 8): the real part
``r`` (w, x, y, z) then the dual part ``d`` (w, x, y, z).  The rigid motion
"rotate by unit quaternion q, then translate by t" is ``σ = t̂ · q`` with
``t̂ = 1 + ε t/2``, i.e. ``r = q``, ``d = ½ (0, t) q``.  ``dq_multiply(a, b)``
composes like matrices: apply ``b`` first, then ``a``.

Three conjugations (named by what they do, since the lecture notes and
Kavan et al. swap the symbols):

* :func:`dq_conjugate_quat`  ``r̄ + ε d̄``   (the inverse of a unit σ);
* :func:`dq_conjugate_dual`  ``r − ε d``;
* :func:`dq_conjugate_both`  ``r̄ − ε d̄``   (used to transform points).

A point ``v`` is moved as ``σ (1 + ε v) conj_both(σ)``.
"""
from __future__ import annotations

import numpy as np

from .errors import KeybakeError
from .quaternion import (
    quat_conjugate, quat_multiply, quat_rotate, quat_slerp, matrix_from_quat,
)

__all__ = [
    "dq_from_quat_translation", "quat_translation_from_dq", "matrix_from_dq", "dq_multiply",
    "dq_conjugate_quat", "dq_conjugate_dual", "dq_conjugate_both", "dq_normalize",
    "dq_transform_point", "screw_from_dq", "dq_sclerp", "dq_dlb", "screw_translation",
    "sclerp_quat_translation",
]

#: Below this rotation angle (radians) the screw is a pure translation.
SCREW_EPS = 1e-12


def _split(dq):
    dq = np.asarray(dq, dtype=np.float64)
    if dq.shape[-1:] != (8,):
        raise KeybakeError(f"dual quaternion: expected shape (..., 8), got {dq.shape}")
    return dq[..., :4], dq[..., 4:]


def _pure(v):
    v = np.asarray(v, dtype=np.float64)
    return np.concatenate([np.zeros(v.shape[:-1] + (1,)), v], axis=-1)


def dq_from_quat_translation(q, t) -> np.ndarray:
    """Unit dual quaternions of "rotate by ``q`` (..., 4), then translate by ``t`` (..., 3)"; shape (..., 8)."""
    q = np.asarray(q, dtype=np.float64)
    d = 0.5 * quat_multiply(_pure(t), q)
    q, d = np.broadcast_arrays(q, d)
    return np.concatenate([q, d], axis=-1)


def quat_translation_from_dq(dq):
    """Rotation (..., 4) and translation (..., 3) of unit dual quaternions (..., 8)."""
    r, d = _split(dq)
    return r.copy(), 2.0 * quat_multiply(d, quat_conjugate(r))[..., 1:]


def matrix_from_dq(dq) -> np.ndarray:
    """Column-vector 4×4 matrices (..., 4, 4) of unit dual quaternions (..., 8)."""
    q, t = quat_translation_from_dq(dq)
    m = np.zeros(q.shape[:-1] + (4, 4))
    m[..., :3, :3] = matrix_from_quat(q)
    m[..., :3, 3] = t
    m[..., 3, 3] = 1.0
    return m


def dq_multiply(a, b) -> np.ndarray:
    """Product ``a b`` (apply ``b`` first), shapes (..., 8)."""
    ar, ad = _split(a)
    br, bd = _split(b)
    return np.concatenate([quat_multiply(ar, br), quat_multiply(ar, bd) + quat_multiply(ad, br)], axis=-1)


def dq_conjugate_quat(dq) -> np.ndarray:
    """``r̄ + ε d̄``: quaternion-conjugate both parts; the inverse of a unit σ."""
    r, d = _split(dq)
    return np.concatenate([quat_conjugate(r), quat_conjugate(d)], axis=-1)


def dq_conjugate_dual(dq) -> np.ndarray:
    """``r − ε d``: negate the dual part."""
    r, d = _split(dq)
    return np.concatenate([r, -d], axis=-1)


def dq_conjugate_both(dq) -> np.ndarray:
    """``r̄ − ε d̄``: both conjugations at once."""
    r, d = _split(dq)
    return np.concatenate([quat_conjugate(r), -quat_conjugate(d)], axis=-1)


def dq_normalize(dq) -> np.ndarray:
    """Project onto unit dual quaternions: ``|r| = 1`` and ``r·d = 0``; shape (..., 8)."""
    r, d = _split(dq)
    n = np.linalg.norm(r, axis=-1, keepdims=True)
    if not np.all(n > 0):
        raise KeybakeError("dual quaternion: expected a non-zero real part, got zero")
    r = r / n
    d = d / n
    d = d - np.sum(r * d, axis=-1, keepdims=True) * r
    return np.concatenate([r, d], axis=-1)


def dq_transform_point(dq, v) -> np.ndarray:
    """Move points ``v`` (..., 3) by unit dual quaternions (..., 8): ``σ (1 + ε v) conj_both(σ)``."""
    r, d = _split(dq)
    v = np.asarray(v, dtype=np.float64)
    pv = np.concatenate([np.ones(v.shape[:-1] + (1,)), np.zeros(v.shape[:-1] + (3,)), _pure(v)], axis=-1)
    return dq_multiply(dq_multiply(np.concatenate([r, d], -1), pv), dq_conjugate_both(np.concatenate([r, d], -1)))[..., 5:]


def screw_from_dq(dq):
    """Screw parameters of unit dual quaternions on the short path (``w >= 0``).

    The same parameters as pytransform3d's
    ``screw_parameters_from_dual_quaternion`` (with the moment ``p × s``
    instead of the point p): the motion rotates by ``angle`` about the line
    through p along ``axis`` while sliding ``pitch · angle`` along it.

    **Infinite pitch.** A pure translation (rotation exactly zero) has
    ``pitch = inf`` (``np.inf``), ``axis`` the translation's direction and
    ``angle`` the distance ``|t|``, so ``angle · axis`` is the translation;
    its moment is zero.  The identity is axis (1, 0, 0), angle 0, pitch inf.
    Any non-zero rotation, however small (1e-13 rad, 1e-300 rad), is a true
    screw about the rotation's own axis: its pitch ``d/θ`` and its axis
    point (about ``|t⊥|/θ`` away) grow without bound as θ → 0 but the motion
    they describe tends to the translation, with no jump to the identity.

    Returns
    -------
    axis : ndarray, shape (..., 3)
        Unit screw axis direction.
    angle : ndarray, shape (...)
        Rotation about the axis, radians in [0, π]; for a pure translation
        its length.
    pitch : ndarray, shape (...)
        Translation along the axis per radian of rotation (units / rad);
        ``inf`` for a pure translation.
    moment : ndarray, shape (..., 3)
        ``p × axis`` for a point p on the axis (zero for pure translations).
    """
    q, t = quat_translation_from_dq(dq)
    q = np.where(q[..., :1] < 0, -q, q)
    w, v = q[..., 0], q[..., 1:]
    s = np.linalg.norm(v, axis=-1)
    rotating = s > 0
    dist = np.linalg.norm(t, axis=-1)
    safe_s = np.where(rotating, s, 1.0)[..., None]
    safe_d = np.where(dist > 0, dist, 1.0)[..., None]
    slide = np.where((dist > 0)[..., None], t / safe_d, np.array([1.0, 0.0, 0.0]))
    axis = np.where(rotating[..., None], v / safe_s, slide)
    angle = np.where(rotating, 2.0 * np.arctan2(s, w), dist)
    along = np.sum(t * axis, axis=-1)
    with np.errstate(over="ignore"):  # d/θ for θ ~ 1e-310: inf, the limit
        pitch = np.where(rotating, along / np.where(rotating, angle, 1.0), np.inf)
        t_perp = t - along[..., None] * axis
        # p × axis = ½ (t⊥ × axis + cot(θ/2) t⊥), cot(θ/2) = w/s for a unit real part
        moment = 0.5 * (np.cross(t_perp, axis) + (t_perp * w[..., None]) / safe_s)
    moment = np.where(rotating[..., None], moment, 0.0)
    return axis, angle, pitch, moment


def screw_translation(axis, angle, t, u) -> np.ndarray:
    """Translation of ``(R, t)^u`` for the rotation ``angle`` about unit ``axis``.

    With ``t = t∥ + t⊥`` split along the axis,
    ``t(u) = u·t∥ + sin(uθ/2)/sin(θ/2) · rot(axis, (u−1)θ/2) t⊥``,
    which tends to ``u·t`` as θ → 0, so tiny angles and pure translations
    need no special case (no division by a vanishing sine).

    Angles past π (the long way, up to 2π) work too.  A full turn (2π)
    that also moves across its axis is no screw (its axis point would be at
    infinity); keybake moves that across-axis part on a straight line.

    Parameters
    ----------
    axis : array_like, shape (..., 3)
    angle : array_like, shape (...)
        Radians in [0, 2π].
    t : array_like, shape (..., 3)
    u : array_like, shape (...)

    Returns
    -------
    ndarray, shape (..., 3)
    """
    axis = np.asarray(axis, dtype=np.float64)
    angle = np.asarray(angle, dtype=np.float64)
    u = np.asarray(u, dtype=np.float64)
    t = np.asarray(t, dtype=np.float64)
    along = np.sum(t * axis, axis=-1, keepdims=True)
    t_par = along * axis
    t_perp = t - t_par
    half = 0.5 * angle
    straight = (half < SCREW_EPS) | (half > np.pi - SCREW_EPS)
    ratio = np.where(straight, u, np.sin(u * half) / np.where(straight, 1.0, np.sin(half)))
    phi = np.where(half > np.pi - SCREW_EPS, 0.0, (u - 1.0) * half)[..., None]
    rotated = t_perp * np.cos(phi) + np.cross(axis, t_perp) * np.sin(phi)
    return u[..., None] * t_par + ratio[..., None] * rotated


def _relative(q0, t0, q1, t1):
    """Axis, angle and translation of ``σ0⁻¹ σ1``, in σ0's frame.

    The sign of ``q1`` is kept: the angle is in [0, 2π], past π when
    ``q0·q1 < 0`` (the long way).  From ``q`` to ``−q`` (a full turn, no axis
    of its own: x is returned) :func:`screw_translation` moves on a straight
    line whatever the axis, and the rotation is quat_slerp's full turn.
    """
    rel = quat_multiply(quat_conjugate(q0), q1)
    v = rel[..., 1:]
    s = np.linalg.norm(v, axis=-1, keepdims=True)
    angle = 2.0 * np.arctan2(s[..., 0], rel[..., 0])
    axis = np.where(s > 0, v / np.where(s > 0, s, 1.0), np.array([1.0, 0.0, 0.0]))
    return axis, angle, quat_rotate(quat_conjugate(q0), t1 - t0)


def dq_sclerp(dq0, dq1, u, *, shortest_path: bool = True) -> np.ndarray:
    """Screw linear interpolation ``σ0 (σ0⁻¹ σ1)^u``: constant-speed screw motion.

    Parameters
    ----------
    dq0, dq1 : array_like, shape (..., 8)
        Unit dual quaternions.
    u : array_like, shape (...)
    shortest_path : bool, keyword-only
        Take ``-σ1`` where the real parts disagree in sign.  Otherwise the
        long screw is taken, in rotation and translation alike.

    Returns
    -------
    ndarray, shape (..., 8)
        Unit dual quaternions; rotation equals slerp of the real parts,
        pure translations move on straight lines.
    """
    q0, t0 = quat_translation_from_dq(dq0)
    q1, t1 = quat_translation_from_dq(dq1)
    if shortest_path:
        q1 = np.where(np.sum(q0 * q1, axis=-1, keepdims=True) < 0, -q1, q1)
    q, t = sclerp_quat_translation(q0, t0, q1, t1, u)
    return dq_from_quat_translation(q, t)


def sclerp_quat_translation(q0, t0, q1, t1, u):
    """ScLERP on (rotation, translation) pairs; returns (q (..., 4), t (..., 3)).

    The signs are taken as given: where ``q0·q1 < 0`` the long screw is
    followed (rotation and translation together); sign-continuous keys give
    the short one.
    """
    u = np.asarray(u, dtype=np.float64)
    axis, angle, td = _relative(q0, t0, q1, t1)
    q = quat_slerp(q0, q1, u, shortest_path=False)
    t = t0 + quat_rotate(q0, screw_translation(axis, angle, td, u))
    return q, t


def dq_dlb(dqs, weights) -> np.ndarray:
    """Dual-quaternion linear blending: normalise ``Σ w_i σ_i``.

    Each ``σ_i`` is first sign-aligned with ``σ_0`` (real parts' dot >= 0).

    Parameters
    ----------
    dqs : array_like, shape (k, ..., 8)
    weights : array_like, shape (k, ...)

    Returns
    -------
    ndarray, shape (..., 8)
    """
    dqs = np.asarray(dqs, dtype=np.float64)
    w = np.asarray(weights, dtype=np.float64)
    sign = np.where(np.sum(dqs[..., :4] * dqs[:1, ..., :4], axis=-1) < 0, -1.0, 1.0)
    blend = np.sum((w * sign)[..., None] * dqs, axis=0)
    return dq_normalize(blend)

