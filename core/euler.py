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

__all__ = ["check_euler_order", "quat_from_euler", "matrix_from_euler", "euler_from_matrix", "euler_from_quat"]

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
