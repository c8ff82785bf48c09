"""Linear blend skinning and dual-quaternion skinning, vectorised in blocks.

Conventions
-----------
* Matrices are column-vector 4×4 (``p' = M p``, translation in the last
  column), shape (S, J, 4, 4): S samples (time codes) of J joints.
* ``joint_indices`` (V, K) and ``weights`` (V, K): K influences per vertex;
  influence k of vertex v is joint ``joint_indices[v, k]`` with weight
  ``weights[v, k]``.
* Output points are (S, V, 3).

Both functions loop over blocks of (samples × vertices) and over the K
influences — never over single vertices or samples — so memory is bounded
by ``block`` (pairs of sample and vertex per block) whatever the mesh size.
See ``docs/skinning.md`` for the formulas.
"""
from __future__ import annotations

import numpy as np

from ..dualquat import dq_from_quat_translation, dq_normalize, quat_translation_from_dq
from ..errors import KeybakeError
from ..quaternion import quat_from_matrix, quat_rotate

__all__ = ["lbs", "dqs", "split_rigid", "inverse_transpose", "unit", "DEFAULT_BLOCK", "SCALE_TOL"]

#: (sample, vertex) pairs per block: 16 k pairs keep the temporaries of one
#: block (K influences × 12 or 8 doubles each) to a few MB, cache-sized,
#: which measured fastest (bench/skin.py).
DEFAULT_BLOCK = 1 << 14
#: A joint whose stretch part A (M₃ = R·A) is within this of the identity
#: (max abs entry) counts as rigid; when every joint is, DQS skips phase one.
SCALE_TOL = 1e-12
#: |det M₃| below this × (largest entry)³: a singular joint for normals (:func:`inverse_transpose`).
SINGULAR = 1e-12


def _check(points, joint_indices, weights, matrices):
    points = np.asarray(points, dtype=np.float64)
    idx = np.asarray(joint_indices)
    w = np.asarray(weights, dtype=np.float64)
    m = np.asarray(matrices, dtype=np.float64)
    if points.ndim not in (2, 3) or points.shape[-1] != 3 or (points.ndim == 3 and points.shape[0] != m.shape[0]):
        raise KeybakeError(f"points: expected shape (V, 3) or (S, V, 3) with S = {m.shape[0] if m.ndim else '?'}"
                           f" samples, got {points.shape}", param="points")
    v = points.shape[-2]
    if idx.ndim == 1:
        idx = idx[:, None]
    if w.ndim == 1:
        w = w[:, None]
    if idx.ndim != 2 or idx.shape[0] != v or w.shape != idx.shape:
        raise KeybakeError(f"joint_indices, weights: expected shape ({v}, K) each, got {idx.shape} and {w.shape}",
                           param="weights")
    if not np.issubdtype(idx.dtype, np.integer):
        raise KeybakeError(f"joint_indices: expected integers, got {idx.dtype}", param="joint_indices")
    if m.ndim != 4 or m.shape[2:] != (4, 4):
        raise KeybakeError(f"skinning_matrices: expected shape (S, J, 4, 4), got {m.shape}", param="skinning_matrices")
    j = m.shape[1]
    if idx.size and (idx.min() < 0 or idx.max() >= j):
        bad = int(np.flatnonzero((idx < 0) | (idx >= j))[0])
        raise KeybakeError(f"joint_indices: expected indices in [0, {j}), got {int(idx.reshape(-1)[bad])} "
                           f"at vertex {bad // idx.shape[1]}", param="joint_indices")
    return points, idx.astype(np.intp), w, m


def _rows(p: np.ndarray, ss: slice, vs: slice) -> np.ndarray:
    """The block's points: (Vb, 3) of shared rest points, or (Sb, Vb, 3) of per-sample ones."""
    return p[vs] if p.ndim == 2 else p[ss, vs]


def _apply(matrices: np.ndarray, p: np.ndarray) -> np.ndarray:
    """(Sb, Vb, 3, k) matrices applied to (Vb, k) or (Sb, Vb, k) vectors."""
    return np.einsum("svij,vj->svi" if p.ndim == 2 else "svij,svj->svi", matrices, p)


def _blocks(s: int, v: int, block: int):
    """(sample slice, vertex slice) pairs covering S × V with about ``block`` pairs each."""
    if block < 1:
        raise KeybakeError(f"block: expected a positive number of (sample, vertex) pairs, got {block}", param="block")
    vb = max(1, min(v, block))
    sb = max(1, block // vb)
    for s0 in range(0, s, sb):
        for v0 in range(0, v, vb):
            yield slice(s0, min(s, s0 + sb)), slice(v0, min(v, v0 + vb))


def lbs(points, joint_indices, weights, skinning_matrices, *, block: int = DEFAULT_BLOCK) -> np.ndarray:
    """Linear blend skinning: ``p'_s = (Σ_k w_k M_{s, j_k}) p`` for every sample s.

    Parameters
    ----------
    points : array_like, shape (V, 3) or (S, V, 3)
        Rest points (already in the space the matrices expect, e.g. after a
        geomBindTransform), shared by every sample or one set per sample
        (e.g. after blend shapes).
    joint_indices : array_like of int, shape (V, K)
    weights : array_like, shape (V, K)
        Used as given (not normalised): ``Σ w = 1`` is the caller's choice.
    skinning_matrices : array_like, shape (S, J, 4, 4)
        Column-vector skinning matrices (joint pose × inverse bind pose).
    block : int, keyword-only
        (sample, vertex) pairs per block; bounds memory.

    Returns
    -------
    ndarray, shape (S, V, 3)
    """
    p, idx, w, m = _check(points, joint_indices, weights, skinning_matrices)
    s, v = m.shape[0], p.shape[-2]
    out = np.empty((s, v, 3))
    top = np.ascontiguousarray(m[:, :, :3, :])  # (S, J, 3, 4): the affine rows
    hom = np.concatenate([p, np.ones(p.shape[:-1] + (1,))], axis=-1)
    for ss, vs in _blocks(s, v, block):
        blend = np.einsum("vk,svkij->svij", w[vs], top[ss][:, idx[vs]])  # Σ_k w_k M_{j_k}
        out[ss, vs] = _apply(blend, _rows(hom, ss, vs))
    return out


def split_rigid(skinning_matrices):
    """Kavan's split of affine matrices ``M = [M₃ | t]`` into a rigid part and a stretch.

    ``M₃ = R · A`` with R the rotation of the polar decomposition (the
    closest rotation to M₃; a mirror keeps det R = +1 and puts the
    reflection in A) and ``A = Rᵀ M₃`` (symmetric scale/shear).  So
    ``M p = R (A p) + t``.

    Parameters
    ----------
    skinning_matrices : array_like, shape (..., 4, 4)

    Returns
    -------
    dq : ndarray, shape (..., 8)
        Unit dual quaternions of (R, t).
    stretch : ndarray, shape (..., 3, 3)
        A.
    """
    m = np.asarray(skinning_matrices, dtype=np.float64)
    m3 = m[..., :3, :3]
    u, sv, vt = np.linalg.svd(m3)
    flip = np.linalg.det(u @ vt) < 0
    if np.any(flip):  # a mirror: the nearest rotation flips the least-stretched axis
        u = u.copy()
        u[flip, :, -1] *= -1.0
    rot = u @ vt
    stretch = np.swapaxes(rot, -1, -2) @ m3
    dq = dq_from_quat_translation(quat_from_matrix(rot), m[..., :3, 3])
    return dq, stretch


def _dlb(sigma: np.ndarray, w: np.ndarray) -> np.ndarray:
    """:func:`keybake.dq_dlb` over the influence axis of (Sb, Vb, K, 8), by einsum.

    Each influence is flipped onto influence 0's hemisphere, then
    ``Σ_k w_k s_k σ_k`` is normalised.  The same arithmetic as ``dq_dlb``;
    contracting with einsum instead of summing a moved axis takes a third of
    the time on (sample × vertex) blocks (bench/skin.py).
    """
    flip = np.einsum("svkc,svc->svk", sigma[..., :4], sigma[:, :, 0, :4]) < 0
    signed = np.where(flip, -w, w)  # (Sb, Vb, K): w broadcast over the samples
    return dq_normalize(np.einsum("svk,svkc->svc", signed, sigma))


def dqs(points, joint_indices, weights, skinning_matrices, *, block: int = DEFAULT_BLOCK) -> np.ndarray:
    """Dual-quaternion skinning (Kavan et al. 2008) with the two-phase treatment of scale.

    Each skinning matrix is split by :func:`split_rigid` into a unit dual
    quaternion σ_j of its rigid part (R_j, t_j) and a stretch A_j.  Then, per
    vertex and sample:

    1. phase one (only when some joint stretches): ``q = Σ_k ŵ_k A_{j_k} p``
       with the weights normalised, ``ŵ = w / Σ w`` (LBS of the stretches);
       otherwise ``q = p``;
    2. phase two: ``σ = DLB(σ_{j_k}, w_k)`` — every σ is first flipped onto
       the hemisphere of the pivot, the influence with the largest weight
       (antipodality: σ and −σ are the same motion), then ``Σ w σ`` is
       normalised (:func:`keybake.dq_dlb`) — and ``p' = σ (1 + ε q) σ̄*``
       (:func:`keybake.dq_transform_point`; computed as ``R q + t`` of σ,
       :func:`keybake.quat_translation_from_dq`, the same motion in fewer
       products).

    A vertex whose weights are all zero has no blend to normalise: it keeps
    its input position.

    Parameters
    ----------
    points, joint_indices, weights, skinning_matrices, block
        As for :func:`lbs`.

    Returns
    -------
    ndarray, shape (S, V, 3)
    """
    p, idx, w, m = _check(points, joint_indices, weights, skinning_matrices)
    s, v = m.shape[0], p.shape[-2]
    dq, stretch = split_rigid(m)  # (S, J, 8), (S, J, 3, 3): once per joint and sample
    stretched = bool(np.abs(stretch - np.eye(3)).max(initial=0.0) > SCALE_TOL)
    # pivot first: dq_dlb aligns every influence with influence 0
    order = np.argsort(-w, axis=1, kind="stable")[:, :1]
    rest = np.ones_like(w, dtype=bool)
    np.put_along_axis(rest, order, False, axis=1)
    perm = np.concatenate([order, np.nonzero(rest)[1].reshape(v, -1)], axis=1) if v else order
    idx = np.take_along_axis(idx, perm, axis=1)
    w = np.take_along_axis(w, perm, axis=1)
    total = w.sum(axis=1)
    live = total != 0
    w_used = np.where(live[:, None], w, np.eye(1, w.shape[1]))  # dead vertices: identity of their pivot…
    every_live = bool(live.all())
    out = np.empty((s, v, 3))
    for ss, vs in _blocks(s, v, block):
        sigma = dq[ss][:, idx[vs]]  # (Sb, Vb, K, 8)
        if stretched:
            nw = w_used[vs] / w_used[vs].sum(axis=1, keepdims=True)
            a = np.einsum("vk,skvij->svij", nw, np.moveaxis(stretch[ss][:, idx[vs]], 2, 1))
            q = _apply(a, _rows(p, ss, vs))
        else:
            q = np.broadcast_to(_rows(p, ss, vs), (ss.stop - ss.start, vs.stop - vs.start, 3))
        blend = _dlb(sigma, w_used[vs])
        # σ (1 + ε q) σ̄* for a unit σ is R q + t: the same motion, a third of the products
        rot, trans = quat_translation_from_dq(blend)
        moved = quat_rotate(rot, q) + trans
        out[ss, vs] = moved if every_live else np.where(live[vs, None], moved, _rows(p, ss, vs))  # …then put back
    return out


def inverse_transpose(m: np.ndarray) -> np.ndarray:
    """Direction matrices (..., 4, 4) of the 3×3 parts' inverse transposes (no translation): how normals move.

    A singular 3×3 part (a joint scaled to zero, a common way to hide a part)
    has no inverse; it gets its cofactor matrix instead, ``det · M⁻ᵀ`` where
    the inverse exists — the same directions, defined everywhere — so its
    normals stay finite (and are unit after the blend's normalisation).
    """
    m3 = np.asarray(m, dtype=np.float64)[..., :3, :3]
    cof = np.stack([np.cross(m3[..., 1, :], m3[..., 2, :]), np.cross(m3[..., 2, :], m3[..., 0, :]),
                    np.cross(m3[..., 0, :], m3[..., 1, :])], axis=-2)  # rows: cofactors of M's rows
    det = np.einsum("...i,...i->...", m3[..., 0, :], cof[..., 0, :])
    scale = np.abs(m3).max(axis=(-1, -2), initial=0.0)
    regular = np.abs(det) > SINGULAR * np.maximum(scale, 1e-300) ** 3
    out = np.zeros(m3.shape[:-2] + (4, 4))
    out[..., :3, :3] = np.where(regular[..., None, None], cof / np.where(regular, det, 1.0)[..., None, None], cof)
    out[..., 3, 3] = 1.0
    return out


def unit(v: np.ndarray) -> np.ndarray:
    """Rows of ``v`` (..., 3) scaled to length 1 (zero rows stay zero)."""
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return v / np.where(n > 0, n, 1.0)
