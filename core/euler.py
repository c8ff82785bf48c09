"""Euler angles in USD's six rotate-op orders.

Conventions
-----------
Angles are **degrees**, always listed (x, y, z) whatever the order, as USD
packs them.  Order ``"XYZ"`` (``rotateXYZ``) rotates about X first, then Y,
then Z: ``R = Rz · Ry · Rx`` for column vectors (scipy's extrinsic ``"xyz"``).
Single-axis orders ``"X"``, ``"Y"``, ``"Z"`` (``rotateX`` …) use only that
angle; the other two must be zero.
"""
from __future__ import annotations

import numpy as np

from .errors import KeybakeError
from .model import EULER_ORDERS
from .quaternion import matrix_from_quat, quat_from_axis_angle, quat_multiply

__all__ = [
    "check_euler_order", "quat_from_euler", "matrix_from_euler", "euler_from_matrix", "euler_from_quat",
    "euler_twin", "euler_filter", "euler_from_quat_filtered",
]

_AXIS = {"X": 0, "Y": 1, "Z": 2}
SINGLE_AXIS_ORDERS = ("X", "Y", "Z")

#: Below this |cos(middle angle)| the pose is treated as gimbal-locked: the
#: last angle is set to 0 and the first absorbs the whole twist.
GIMBAL_EPS = 1e-9


def check_euler_order(order: str) -> str:
    """Return ``order`` upper-cased if it is one of USD's; raise otherwise."""
    key = str(order).upper()
    if key not in EULER_ORDERS and key not in SINGLE_AXIS_ORDERS:
        raise KeybakeError(f"unknown Euler order {order!r}; expected one of {', '.join(EULER_ORDERS)}")
    return key


def _full_order(order: str) -> str:
    order = check_euler_order(order)
    return "XYZ" if order in SINGLE_AXIS_ORDERS else order


def quat_from_euler(degrees, order: str = "XYZ") -> np.ndarray:
    """Quaternions (w first) of Euler angles.

    Parameters
    ----------
    degrees : array_like, shape (..., 3)
        Angles about x, y, z in degrees.
    order : str
        One of XYZ XZY YXZ YZX ZXY ZYX (first letter applied first).

    Returns
    -------
    ndarray, shape (..., 4)
    """
    angles = np.radians(np.asarray(degrees, dtype=np.float64))
    if angles.shape[-1:] != (3,):
        raise KeybakeError(f"euler: expected shape (..., 3), got {angles.shape}")
    q = None
    for letter in _full_order(order):
        axis = np.zeros(3)
        axis[_AXIS[letter]] = 1.0
        qi = quat_from_axis_angle(axis, angles[..., _AXIS[letter]])
        q = qi if q is None else quat_multiply(qi, q)
    return q


def matrix_from_euler(degrees, order: str = "XYZ") -> np.ndarray:
    """Rotation matrices (column vectors) of Euler angles; shape (..., 3, 3)."""
    return matrix_from_quat(quat_from_euler(degrees, order))


def euler_from_matrix(m, order: str = "XYZ") -> np.ndarray:
    """Euler angles (degrees, listed x, y, z) of rotation matrices.

    The middle angle lies in [-90°, 90°], the others in (-180°, 180°].  At
    gimbal lock (middle angle ±90°) the last angle is 0.  Never NaN.

    Parameters
    ----------
    m : array_like, shape (..., 3, 3)
    order : str

    Returns
    -------
    ndarray, shape (..., 3)
    """
    m = np.asarray(m, dtype=np.float64)
    i, j, k = (_AXIS[c] for c in _full_order(order))
    eps = 1.0 if (j - i) % 3 == 1 else -1.0  # +1 for cyclic orders (XYZ, YZX, ZXY)
    cos_b = np.hypot(m[..., i, i], m[..., j, i])
    b = np.arctan2(-eps * m[..., k, i], cos_b)
    locked = cos_b < GIMBAL_EPS
    a = np.where(locked, np.arctan2(-eps * m[..., j, k], m[..., j, j]), np.arctan2(eps * m[..., k, j], m[..., k, k]))
    # c from M' = R · R_i(a)⁻¹ = R_k(c) · R_j(b), whose column j is R_k(c) e_j: unit-size
    # entries, so c stays accurate near gimbal lock (column i of R shrinks with cos b there)
    ca, sa = np.cos(a), np.sin(a)
    col_i = ca * m[..., i, j] - eps * sa * m[..., i, k]
    col_j = ca * m[..., j, j] - eps * sa * m[..., j, k]
    c = np.where(locked, 0.0, np.arctan2(-eps * col_i, col_j))
    out = np.empty(m.shape[:-2] + (3,))
    out[..., i], out[..., j], out[..., k] = a, b, c
    out = np.degrees(out)
    # atan2 gives -π for a -0.0 (or underflowing negative) sine: keep (-180°, 180°]
    out[out == -180.0] = 180.0
    return out


def euler_from_quat(q, order: str = "XYZ") -> np.ndarray:
    """Euler angles (degrees, listed x, y, z) of quaternions (..., 4); see :func:`euler_from_matrix`."""
    return euler_from_matrix(matrix_from_quat(q), order)


def euler_twin(degrees, order: str = "XYZ") -> np.ndarray:
    """The other Euler triple of the same rotation, in any of USD's orders.

    For ``R = R_k(c) · R_j(b) · R_i(a)`` (first axis i, middle j, last k) the
    triple ``(a + 180°, 180° − b, c + 180°)`` gives the same matrix, whatever
    the order's parity: ``R_k(π) R_j(π − b) R_i(π) = R_j(b − π) R_k(π) R_i(π)``
    (a half turn about k reverses j) and ``R_k(π) R_i(π) = R_j(π)``.  So the
    middle axis of ``order`` is the one reflected, the other two turn by 180°;
    e.g. ``"ZXY"`` (first Z, middle X, last Y) maps ``(x, y, z)`` to
    ``(180 − x, y + 180, z + 180)``.  Single-axis orders have no twin (the
    input is returned).

    Parameters
    ----------
    degrees : array_like, shape (..., 3)
        Angles listed x, y, z.
    order : str

    Returns
    -------
    ndarray, shape (..., 3)
    """
    order = check_euler_order(order)
    out = np.array(degrees, dtype=np.float64)
    if order in SINGLE_AXIS_ORDERS:
        return out
    first, middle, last = (_AXIS[c] for c in order)
    out[..., first] += 180.0
    out[..., middle] = 180.0 - out[..., middle]
    out[..., last] += 180.0
    return out


def _wrap(d):
    """Angle differences (degrees) brought into [-180, 180]."""
    return d - 360.0 * np.round(d / 360.0)


def _distance(a, b):
    """Sum over the axes of |a − b| modulo 360° (Blender's measure), shape (...)."""
    return np.abs(_wrap(a - b)).sum(axis=-1)


def _place_locked(e, chosen, locked, near, order):
    """``chosen`` (tracks, n, 3) with each gimbal-locked key moved to its family member nearest ``near``.

    At a middle angle of ±90° ``R_j(±90°) R_i(a) = R_k(σ a) R_j(±90°)``, so
    only ``C = c + σ a`` matters (σ = −ε·sign(sin b), ε = +1 for cyclic
    orders): moving a by δ and c by −σδ keeps the rotation.  The member
    nearest ``near`` (least squares, modulo 360°) splits the gap
    ``g = C − (σ a_near + c_near)`` evenly between a and c.  Along a run of
    locked keys g follows C continuously from the run's first key (a
    turntable spinning at the lock stays continuous past 180°).
    """
    i, j, k = (_AXIS[c] for c in order)
    eps = 1.0 if (j - i) % 3 == 1 else -1.0
    sigma = -eps * np.sign(np.sin(np.radians(e[..., j])))
    family = e[..., k] + sigma * e[..., i]
    gap = _wrap(family - sigma * near[..., i] - near[..., k])
    chained = np.zeros_like(locked)
    chained[:, 1:] = locked[:, 1:] & locked[:, :-1] & (sigma[:, 1:] == sigma[:, :-1])
    drift = np.zeros_like(gap)
    drift[:, 1:] = np.where(chained[:, 1:], _wrap(np.diff(family, axis=1)), 0.0)
    drift = np.cumsum(drift, axis=1)
    idx = np.arange(e.shape[1])[None, :]
    start = np.maximum.accumulate(np.where(locked & ~chained, idx, 0), axis=1)
    rows = np.arange(e.shape[0])[:, None]
    gap = gap[rows, start] + drift - drift[rows, start]
    placed = chosen.copy()
    placed[..., i] = near[..., i] + sigma * gap / 2.0
    placed[..., k] = near[..., k] + gap / 2.0
    placed[..., j] = e[..., j]
    return np.where(locked[..., None], placed, chosen)


def euler_filter(degrees, order: str = "XYZ", *, reference=None) -> np.ndarray:
    """Make an Euler-angle sequence continuous: key by key, the equivalent triple nearest the previous one.

    Each key may be replaced by its :func:`euler_twin` and by ±360° on any
    axis (Blender's discontinuity filter, Maya's ``setToClosestSolution``);
    of those, the one nearest the previous *filtered* key (sum of absolute
    axis differences) is kept.  A gimbal-locked key (middle angle ±90°,
    within :data:`GIMBAL_EPS` of cos = 0) stands for a whole family of
    triples; the member nearest the previous key is taken.  Every output key
    is the same rotation as its input key.

    Computed for all keys at once, no loop over keys: the twin map T is an
    involution that preserves distances modulo 360° (``|T x − T y| ≡ |x − y|``
    per axis), so whether a key must switch between "as given" and "twin"
    relative to the previous (non-locked) key depends on the input alone; the
    choices are a cumulative XOR of those switches.  Locked keys are then
    placed relative to the last non-locked key before them, and the ±360°
    part is an unwrap of the result (cumulative sum of wrapped steps, then
    each key moved by the whole number of turns that puts it there, so its
    value stays exact).

    Near (not at) gimbal lock the first and last angles may still move much
    more than the rotation does (that is what Euler angles do there).  A run
    of locked keys is placed from the key before the run (or the reference,
    or the run's own first key) and then follows its family continuously;
    the first free key after a run chooses its twin relative to the free
    key before the run.

    Parameters
    ----------
    degrees : array_like, shape (..., n, 3)
        Angles (degrees, listed x, y, z) of n keys; leading axes are
        independent tracks.
    order : str
        One of USD's orders (``XYZ`` … or single-axis ``X``, ``Y``, ``Z``).
    reference : array_like, shape (..., 3), optional
        Where to start: the first key is the equivalent triple nearest it
        (e.g. the authored angles of the first key).  Default: the first
        key as given.

    Returns
    -------
    ndarray, shape (..., n, 3)
    """
    order = check_euler_order(order)
    e = np.array(degrees, dtype=np.float64)
    if e.ndim < 2 or e.shape[-1] != 3:
        raise KeybakeError(f"euler: expected shape (..., n, 3), got {e.shape}")
    lead, n = e.shape[:-2], e.shape[-2]
    if n == 0:
        return e
    e = e.reshape(-1, n, 3)
    ref = None if reference is None else np.broadcast_to(np.asarray(reference, dtype=np.float64), lead + (3,)).reshape(-1, 3)
    out = _filter_tracks(e, order, ref)
    return out.reshape(lead + (n, 3))


def _filter_tracks(e, order, ref):
    """:func:`euler_filter` on (tracks, n, 3) with ``ref`` (tracks, 3) or None."""
    tracks, n, _ = e.shape
    if order in SINGLE_AXIS_ORDERS:
        chosen = e
    else:
        chosen = _pick_twins(e, order, ref)
    first = chosen[:, :1, :]
    if ref is not None:
        first = ref[:, None, :] + _wrap(first - ref[:, None, :])
    steps = _wrap(np.diff(chosen, axis=1))
    target = np.concatenate([first, first + np.cumsum(steps, axis=1)], axis=1)
    return chosen + 360.0 * np.round((target - chosen) / 360.0)


def _pick_twins(e, order, ref):
    """Per key, the given triple or its twin (locked keys: their family member), before unwrapping."""
    tracks, n, _ = e.shape
    twin = euler_twin(e, order)
    locked = np.abs(np.cos(np.radians(e[..., _AXIS[order[1]]]))) < GIMBAL_EPS
    idx = np.arange(n)
    # index of the last non-locked key at or before each key (-1: none yet)
    last_free = np.maximum.accumulate(np.where(locked, -1, idx[None, :]), axis=1)
    prev_free = np.concatenate([np.full((tracks, 1), -1), last_free[:, :-1]], axis=1)
    rows = np.arange(tracks)[:, None]
    anchor = e[rows, np.maximum(prev_free, 0)]  # the previous free key, as given
    has_anchor = prev_free >= 0
    switch = has_anchor & (_distance(twin, anchor) < _distance(e, anchor))
    if ref is not None:  # the first free key is measured from the reference
        starts = ~has_anchor & ~locked
        near_ref = _distance(twin, ref[:, None, :]) < _distance(e, ref[:, None, :])
        switch |= starts & near_ref
    switch &= ~locked
    use_twin = (np.cumsum(switch, axis=1) % 2).astype(bool)
    chosen = np.where(use_twin[..., None], twin, e)
    if locked.any():
        # near: the previous free key (as chosen); before any, the reference or the run's first key
        run_start = np.maximum.accumulate(np.where(locked & ~np.concatenate(
            [np.zeros((tracks, 1), bool), locked[:, :-1]], axis=1), idx[None, :], 0), axis=1)
        fallback = ref[:, None, :] if ref is not None else e[rows, run_start]
        near = np.where(has_anchor[..., None], chosen[rows, np.maximum(prev_free, 0)], fallback)
        chosen = _place_locked(e, chosen, locked, near, order)
    return chosen


def euler_from_quat_filtered(q, order: str = "XYZ", reference=None) -> np.ndarray:
    """Continuous Euler angles of a quaternion sequence: :func:`euler_from_quat` then :func:`euler_filter`.

    Parameters
    ----------
    q : array_like, shape (..., n, 4)
        w-first quaternions of n keys (any signs).
    order : str
    reference : array_like, shape (..., 3), optional
        Start near these angles (e.g. the authored first key).

    Returns
    -------
    ndarray, shape (..., n, 3)
        Degrees, listed x, y, z; each key is the rotation of its quaternion.
    """
    q = np.asarray(q, dtype=np.float64)
    if q.ndim < 2 or q.shape[-1] != 4:
        raise KeybakeError(f"q: expected shape (..., n, 4), got {q.shape}")
    return euler_filter(euler_from_quat(q, order), order, reference=reference)
