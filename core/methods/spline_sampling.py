"""Sampling the spline methods: per-interval polynomials in u, one gather per sample.

On interval i the rotation ``q_i exp(φ(u))`` of a rotation vector cubic in
``u = τ/h_i`` is ``cos(θ/2) q_i + sin(θ/2)/θ · P(u)`` with
``P(u) = q_i ⊗ (0, φ(u))``, itself a cubic in u with ``|P| = |φ| = θ`` (q_i
is a unit quaternion).  So a sample needs one gather of the interval's
coefficients (P, any extra polynomials, the values), one small contraction
with ``(u, u², u³)``, a norm, a sine and a cosine, and a renormalisation.
"""
from __future__ import annotations

import numpy as np

from ..quaternion import quat_multiply
from .base import Scratch

__all__ = ["u_tables", "evaluate_u_tables", "BLOCK"]

def u_tables(q, rotvec_coeffs, dt, value_coeffs, extra=()):
    """Tables of polynomials in u = τ/h for :func:`evaluate_u_tables`: (K, w) for u⁰, (K, 3, w) for u¹…u³.

    Columns: ``P(u) = q_i ⊗ (0, φ(u))`` (4; |P| = |φ| because q_i is a unit
    quaternion, and ``q_i ⊗ exp(φ) = cos(θ/2) q_i + sin(θ/2)/θ · P``), then any
    ``extra`` rotation-vector-like polynomials (3 each), then the value
    polynomials (c each); power 0 holds ``q_i`` in place of P(0) = 0.
    """
    h = [dt ** k for k in range(4)]
    tables = []
    for k in range(4):
        if k == 0:
            rot = [q] + [np.zeros((len(q), 3)) for _ in extra]
        else:
            c = rotvec_coeffs[k - 1]
            rot = [quat_multiply(q, np.concatenate([np.zeros((len(q), 1)), c], axis=1))]
            rot += [e[k - 1] for e in extra]
        cols = [a * h[k][:, None] for a in rot[:1] + rot[1:]] if k else rot
        tables.append(np.concatenate(cols + [value_coeffs[k] * h[k][:, None]], axis=1))
    # (K, w) at u⁰ and (K, 3, w) for u¹, u², u³: one gather each per sample
    return tables[0], np.ascontiguousarray(np.stack(tables[1:], axis=1))


#: Samples per pass of :func:`evaluate_u_tables` (its temporaries stay in cache).
BLOCK = 4096


def evaluate_u_tables(tables, i0, u, out_r, outs, work: Scratch | None = None) -> None:
    """Fill ``out_r`` (m, 4) with ``q_i exp(φ(u))`` and the arrays ``outs`` with the other polynomials.

    ``outs`` are (m, w_k) arrays whose widths partition the remaining columns
    (the extra polynomials, without constant, then the values).  ``work``
    holds the temporaries (pass the same one for every block of a bake, so
    they are allocated once).
    """
    work = Scratch() if work is None else work
    for a in range(0, len(u), BLOCK):
        sl = slice(a, a + BLOCK)
        _u_block(tables, i0[sl], u[sl], out_r[sl], [o[sl] for o in outs], work)


def _u_block(tables, i0, u, out_r, outs, work):
    # numpy is several times slower on (m, w) views with a row stride than
    # on one column at a time, so the element-wise steps below go column by
    # column (the same operations on the same numbers: the same bits).
    k0, powers = tables
    m = len(u)
    uu = work.get("uu", m, 3)
    uu[:, 0] = u
    np.multiply(u, u, out=uu[:, 1])
    np.multiply(uu[:, 1], u, out=uu[:, 2])
    gathered = np.take(powers, i0, axis=0, mode="clip", out=work.get("powers", m * 3, powers.shape[2]).reshape(m, 3, -1))
    v = np.einsum("mk,mkc->mc", uu, gathered, out=work.get("v", m, k0.shape[1]))
    base = np.take(k0, i0, axis=0, mode="clip", out=work.get("base", m, k0.shape[1]))
    p = v[:, :4]
    theta = np.sqrt(np.einsum("ij,ij->i", p, p, out=work.get("theta", m)), out=work.get("theta", m))
    half = np.multiply(0.5, theta, out=work.get("half", m))
    b = np.sin(half, out=work.get("b", m))
    theta[theta == 0] = 1.0  # sin(θ/2)/θ; where θ = 0, P = 0 and b is irrelevant
    b /= theta
    np.cos(half, out=half)
    for c in range(4):  # q_i cos(θ/2) + P sin(θ/2)/θ
        np.multiply(base[:, c], half, out=out_r[:, c])
        out_r[:, c] += np.multiply(v[:, c], b, out=theta)
    # |P| = θ holds only up to rounding: where the rates are huge (keys an ulp
    # apart) the terms of P(u) cancel and leave a part along q_i, so the sum
    # is renormalised (one norm per sample; exact unit quaternions are unchanged).
    norm = np.sqrt(np.einsum("ij,ij->i", out_r, out_r, out=theta), out=theta)
    out_r /= norm[:, None]
    c = 4
    for o in outs:
        for k in range(o.shape[1]):
            np.add(v[:, c + k], base[:, c + k], out=o[:, k])
        c += o.shape[1]
