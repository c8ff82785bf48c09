"""4×4 affine matrices ⇄ translation, rotation, scale.

Conventions
-----------
Matrices are **column-vector** (``p' = M @ p``, translation in the last
column), shape (..., 4, 4).  ``M = T · R · S``: scale first, then rotate, then
translate.  USD's ``GfMatrix4d`` is row-vector: pass its transpose.
"""
from __future__ import annotations

import numpy as np

from .errors import KeybakeError
from .quaternion import matrix_from_quat, quat_angle, quat_from_matrix, quat_make_continuous

__all__ = ["matrix_from_trs", "trs_from_matrix", "SHEAR_TOL", "SINGULAR_TOL"]

#: Relative off-diagonal stretch above which a key is reported as sheared.
SHEAR_TOL = 1e-6
#: Smallest singular value, relative to the largest, of an invertible 3×3 part.
SINGULAR_TOL = 1e-12


def matrix_from_trs(translation, rotation, scale) -> np.ndarray:
    """Compose ``T · R · S``.

    Parameters
    ----------
    translation : array_like, shape (..., 3)
    rotation : array_like, shape (..., 4)
        Unit quaternions, w first.
    scale : array_like, shape (..., 3)

    Returns
    -------
    ndarray, shape (..., 4, 4)
        Column-vector matrices.
    """
    t = np.asarray(translation, dtype=np.float64)
    s = np.asarray(scale, dtype=np.float64)
    r = matrix_from_quat(rotation)
    shape = np.broadcast_shapes(t.shape[:-1], s.shape[:-1], r.shape[:-2])
    m = np.zeros(shape + (4, 4))
    m[..., :3, :3] = r * s[..., None, :]
    m[..., :3, 3] = t
    m[..., 3, 3] = 1.0
    return m


def trs_from_matrix(m):
    """Decompose affine matrices into translation, rotation and scale.

    The 3×3 part ``A`` is split by polar decomposition ``A = R · P`` (SVD);
    the scale is ``diag(P)``.  Off-diagonal ``P`` (shear) is dropped and
    reported.  A negative determinant becomes a negative scale on one axis,
    the same axis for every key of the sequence (the one giving the smallest
    total rotation), so a mirrored track stays continuous.

    Parameters
    ----------
    m : array_like, shape (n, 4, 4)
        A sequence of column-vector matrices (bottom row 0, 0, 0, 1).

    Returns
    -------
    translation : ndarray, shape (n, 3)
    rotation : ndarray, shape (n, 4)
        Sign-continuous unit quaternions, w first.
    scale : ndarray, shape (n, 3)
    sheared : ndarray of bool, shape (n,)

    Raises
    ------
    KeybakeError
        If a matrix is not finite or its 3×3 part is singular (WHERE names
        the key index).
    """
    m = np.asarray(m, dtype=np.float64)
    if m.ndim != 3 or m.shape[1:] != (4, 4):
        raise KeybakeError(f"matrix: expected shape (n, 4, 4), got {m.shape}")
    if not np.all(np.isfinite(m)):
        bad = int(np.flatnonzero(~np.all(np.isfinite(m), axis=(1, 2)))[0])
        raise KeybakeError("expected finite numbers, got NaN or Inf", channel="matrix", key=bad)
    a = m[:, :3, :3]
    scale = np.linalg.norm(a, axis=1)  # column lengths: the scale when there is no shear
    rot = a / np.where(scale > 0, scale, 1.0)[:, None, :]
    gram = np.swapaxes(rot, 1, 2) @ rot
    plain = (np.abs(gram - np.eye(3)).max(axis=(1, 2)) <= SHEAR_TOL) & (np.linalg.det(rot) > 0)
    plain &= scale.min(axis=1) > SINGULAR_TOL * scale.max(axis=1)
    sheared = np.zeros(len(m), dtype=bool)
    if not plain.all():  # mirrored, sheared or singular keys: polar decomposition
        hard = ~plain
        rot[hard], scale[hard], sheared[hard] = _polar(a[hard], np.flatnonzero(hard))
    rotation = quat_make_continuous(quat_from_matrix(rot))
    return m[:, :3, 3].copy(), rotation, scale, sheared


def _polar(a, keys):
    """Rotation, scale = diag(P) and shear flags of ``a = R · P`` (k, 3, 3), by SVD."""
    u, sv, vt = np.linalg.svd(a)
    singular = sv[:, -1] <= SINGULAR_TOL * np.maximum(sv[:, 0], 1e-300)
    if np.any(singular):
        i = int(np.flatnonzero(singular)[0])
        raise KeybakeError(
            f"singular 3x3 part (zero scale), expected an invertible one; smallest singular value {sv[i, -1]:g}",
            channel="matrix", key=int(keys[i]),
        )
    mirror = np.ones((len(a), 3))
    negative = np.linalg.slogdet(a)[0] < 0  # the sign without overflow (entries near 1e308)
    if np.any(negative):
        mirror[negative, _mirror_axis(a[negative])] = -1.0
    a = a * mirror[:, None, :]  # det > 0 everywhere now
    u, sv, vt = np.linalg.svd(a)
    rot = u @ vt
    p = np.swapaxes(vt, -1, -2) @ (sv[:, :, None] * vt)
    scale = np.diagonal(p, axis1=-2, axis2=-1) * mirror
    off = p - np.diagonal(p, axis1=-2, axis2=-1)[..., None] * np.eye(3)
    sheared = np.max(np.abs(off), axis=(1, 2)) > SHEAR_TOL * sv[:, 0]
    return rot, scale, sheared


def _mirror_axis(a) -> int:
    """The axis whose negation leaves the smallest total rotation in ``a`` (k, 3, 3)."""
    cost = []
    for axis in range(3):
        flip = np.ones(3)
        flip[axis] = -1.0
        u, _, vt = np.linalg.svd(a * flip)
        q = quat_from_matrix(u @ vt)
        cost.append(float(np.sum(quat_angle(q, np.array([1.0, 0, 0, 0])))))
    return int(np.argmin(cost))

