"""Track hierarchy (``Track.parent``) and world-space composition of affine maps.

Conventions
-----------
Affine maps are column-vector 3×4 arrays ``[A | b]`` (``p' = A p + b``),
shape (..., 3, 4); a local key is ``T · R · S`` (scale, then rotate, then
translate).  The world map of a track is its parent's world map times its
own local map.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import KeybakeError

__all__ = ["Forest", "forest", "affine_from_trs", "compose", "shell_error", "soa_from_trs", "soa_from_affine",
           "soa_compose", "soa_shell_error"]


@dataclass(frozen=True)
class Forest:
    """Parent links of n tracks as index arrays.

    Attributes
    ----------
    parent : ndarray, shape (n,)
        Index of each track's parent track, -1 for a root.
    depth : ndarray, shape (n,)
        0 for a root, parent's depth + 1 otherwise.
    height : ndarray, shape (n,)
        Length of the longest chain of descendants below (0 for a leaf).
    root : ndarray, shape (n,)
        Index of each track's root (its tree).
    """

    parent: np.ndarray
    depth: np.ndarray
    height: np.ndarray
    root: np.ndarray

    def levels(self, members) -> list[np.ndarray]:
        """``members`` (track indices) split by depth, shallowest first."""
        members = np.asarray(members, dtype=np.intp)
        depths = self.depth[members]
        return [members[depths == d] for d in range(int(depths.max()) + 1 if members.size else 0)]

    def trees(self) -> list[np.ndarray]:
        """Track indices of each tree (roots in track order), parents before children."""
        out = []
        for r in np.flatnonzero(self.parent < 0):
            members = np.flatnonzero(self.root == r)
            out.append(members[np.argsort(self.depth[members], kind="stable")])
        return out


def _parent_of(track, by_label: dict, by_name: dict) -> int:
    """Index of ``track``'s parent: ``Track.parent`` (a label or a name), else a UsdSkel joint path's parent."""
    if track.parent:
        hit = by_label.get(track.parent, by_name.get(track.parent))
        if hit is None:
            return -1  # the parent prim is not animated: the track's frame is fixed relative to the world
        return hit
    if track.joint and "/" in track.joint:
        return by_label.get(f"{track.name}[{track.joint.rsplit('/', 1)[0]}]", -1)
    return -1


def forest(tracks, *, world: bool = True) -> Forest:
    """The hierarchy of ``tracks`` (every track a root when ``world`` is False).

    A ``parent`` naming no track leaves the track a root.  A joint of a
    UsdSkel animation (``joint`` = "hips/spine") has the joint above it on
    the same animation as its parent.

    Raises
    ------
    KeybakeError
        A cycle of parent links.
    """
    n = len(tracks)
    parent = np.full(n, -1, dtype=np.intp)
    if world:
        by_label = {t.label: j for j, t in enumerate(tracks)}
        by_name = {}
        for j, t in enumerate(tracks):
            by_name.setdefault(t.name, j) if t.joint is None else None
        for j, t in enumerate(tracks):
            p = _parent_of(t, by_label, by_name)
            parent[j] = -1 if p == j else p
    depth = np.full(n, -1, dtype=np.intp)
    root = np.arange(n, dtype=np.intp)
    for j in range(n):
        chain = []
        k = j
        while k >= 0 and depth[k] < 0:
            if k in chain:
                raise KeybakeError("expected parent links without a cycle, got a cycle through "
                                   f"{[tracks[i].label for i in chain]}", track=tracks[j].label)
            chain.append(k)
            k = parent[k]
        base, top = (-1, None) if k < 0 else (depth[k], root[k])
        for i in reversed(chain):
            base += 1
            depth[i] = base
            top = i if top is None else top
            root[i] = top
    height = np.zeros(n, dtype=np.intp)
    for j in np.argsort(-depth, kind="stable"):  # deepest first: children before parents
        if parent[j] >= 0:
            height[parent[j]] = max(height[parent[j]], height[j] + 1)
    return Forest(parent, depth, height, root)


def affine_from_trs(translation, rotation, scale) -> np.ndarray:
    """``T · R · S`` as 3×4 maps, shape (..., 3, 4), from (..., 3), (..., 4) w first, (..., 3).

    The rotation is ``R(q / |q|)`` (any non-zero quaternion), written entry by
    entry: this runs on every checked sample, so no (..., 3, 3) temporaries.
    """
    q = np.asarray(rotation, dtype=np.float64)
    s = np.asarray(scale, dtype=np.float64)
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    k = 2.0 / (w * w + x * x + y * y + z * z)
    x2, y2, z2 = x * k, y * k, z * k
    xx, yy, zz, xy, xz, yz = x * x2, y * y2, z * z2, x * y2, x * z2, y * z2
    wx, wy, wz = w * x2, w * y2, w * z2
    sx, sy, sz = s[..., 0], s[..., 1], s[..., 2]
    out = np.empty(np.broadcast_shapes(q.shape[:-1], s.shape[:-1]) + (3, 4))
    out[..., 0, 0] = (1.0 - (yy + zz)) * sx
    out[..., 0, 1] = (xy - wz) * sy
    out[..., 0, 2] = (xz + wy) * sz
    out[..., 1, 0] = (xy + wz) * sx
    out[..., 1, 1] = (1.0 - (xx + zz)) * sy
    out[..., 1, 2] = (yz - wx) * sz
    out[..., 2, 0] = (xz - wy) * sx
    out[..., 2, 1] = (yz + wx) * sy
    out[..., 2, 2] = (1.0 - (xx + yy)) * sz
    out[..., 3] = translation
    return out


def compose(a, b) -> np.ndarray:
    """The map ``a · b`` (apply ``b`` first), shape (..., 3, 4)."""
    out = np.empty(np.broadcast_shapes(a.shape, b.shape))
    np.matmul(a[..., :3], b[..., :3], out=out[..., :3])
    out[..., 3] = np.einsum("...ij,...j->...i", a[..., :3], b[..., 3]) + a[..., 3]
    return out


def shell_error(delta, radius: float) -> np.ndarray:
    """Largest ``|Δ p|`` over the six points ``p = ±R e_i`` (ACL's shell), shape (...,).

    ``delta`` (..., 3, 4) is the difference of two affine maps, so the
    displacement of a point is ``Δ p``: ``|±R c_i + b|² = R²|c_i|² + |b|² ± 2R c_i·b``
    for the columns ``c_i`` of its linear part and its translation ``b``.
    """
    cols = delta[..., :3]
    b = delta[..., 3]
    b2 = np.einsum("...i,...i->...", b, b)
    c2 = np.einsum("...ij,...ij->...j", cols, cols)
    cb = np.abs(np.einsum("...ij,...i->...j", cols, b))
    sq = radius * radius * c2 + 2.0 * radius * cb
    return np.sqrt(np.max(sq, axis=-1) + b2)


# -- component-major ("SoA") maps: shape (12, P), row 4·i + j holds entry (i, j) of each map. --
# The reduce search evaluates millions of maps; contiguous rows make every step a plain
# elementwise pass (several times faster than (P, 3, 4) arrays with strided entries).


def soa_from_trs(translation, rotation, scale) -> np.ndarray:
    """``T · R · S`` of (P, 3), (P, 4) w first (any non-zero length), (P, 3) as a (12, P) array."""
    w, x, y, z = (np.ascontiguousarray(rotation[:, i]) for i in range(4))
    sx, sy, sz = (scale[:, i] for i in range(3))
    k = 2.0 / (w * w + x * x + y * y + z * z)
    x2, y2, z2 = x * k, y * k, z * k
    xx, yy, zz, xy, xz, yz = x * x2, y * y2, z * z2, x * y2, x * z2, y * z2
    wx, wy, wz = w * x2, w * y2, w * z2
    out = np.empty((12, len(w)))
    np.multiply(1.0 - (yy + zz), sx, out=out[0])
    np.multiply(xy - wz, sy, out=out[1])
    np.multiply(xz + wy, sz, out=out[2])
    out[3] = translation[:, 0]
    np.multiply(xy + wz, sx, out=out[4])
    np.multiply(1.0 - (xx + zz), sy, out=out[5])
    np.multiply(yz - wx, sz, out=out[6])
    out[7] = translation[:, 1]
    np.multiply(xz - wy, sx, out=out[8])
    np.multiply(yz + wx, sy, out=out[9])
    np.multiply(1.0 - (xx + yy), sz, out=out[10])
    out[11] = translation[:, 2]
    return out


def soa_from_affine(maps) -> np.ndarray:
    """(..., 3, 4) maps as a (12, P) array (P = the product of the leading shape)."""
    return np.ascontiguousarray(np.asarray(maps).reshape(-1, 12).T)


def soa_compose(a, b) -> np.ndarray:
    """``a · b`` of (12, P) maps."""
    out = np.empty(np.broadcast_shapes(a.shape, b.shape))
    for i in range(3):
        ai0, ai1, ai2 = a[4 * i], a[4 * i + 1], a[4 * i + 2]
        for j in range(4):
            out[4 * i + j] = ai0 * b[j] + ai1 * b[4 + j] + ai2 * b[8 + j]
        out[4 * i + 3] += a[4 * i + 3]
    return out


def soa_shell_error(delta, radius: float) -> np.ndarray:
    """:func:`shell_error` of (12, P) map differences, shape (P,)."""
    b0, b1, b2 = delta[3], delta[7], delta[11]
    best = None
    for j in range(3):
        c0, c1, c2 = delta[j], delta[4 + j], delta[8 + j]
        sq = radius * radius * (c0 * c0 + c1 * c1 + c2 * c2) + 2.0 * radius * np.abs(c0 * b0 + c1 * b1 + c2 * b2)
        best = sq if best is None else np.maximum(best, sq, out=best)
    return np.sqrt(best + (b0 * b0 + b1 * b1 + b2 * b2))
