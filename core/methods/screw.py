"""Methods that couple rotation and translation: screw (ScLERP) and dlb."""
from __future__ import annotations

import numpy as np

from ..dualquat import dq_from_quat_translation, dq_normalize, quat_translation_from_dq, sclerp_quat_translation
from ..quaternion import quat_conjugate, quat_multiply, quat_rotate
from .base import Keys, Method, Query, keys_at_ends, lerp, lerp_keys
from .linear import IntervalMethod, _bounded, interval_table

__all__ = ["Screw", "Dlb", "screw_table", "screw_plain"]


def _unit_scale(t0, t1):
    """Power-of-two exponents ``e`` per row with ``|t·2^-e| <= 1``: exact rescaling.

    Screw and dual-quaternion maths on translations near 1e308 would
    overflow; they are linear in the translation, so they run on
    ``t·2^-e`` and the result is scaled back by ``2^e``, which is exact.
    """
    biggest = np.maximum(np.abs(t0).max(axis=1), np.abs(t1).max(axis=1))
    return np.frexp(biggest)[1]


def screw_table(keys: Keys) -> dict:
    """:func:`~keybake.methods.linear.interval_table` plus the screw's translation terms per interval."""
    tab = interval_table(keys)
    nxt = tab["next"]
    q0, q1 = keys.rotation, keys.rotation[nxt]
    # (R, t)^u translation = u·t∥ + sin(uθ)/sin θ · rot(axis, (u−1)θ) t⊥ in key i's frame
    # (θ = half the rotation angle = the slerp arc); rotated into the parent frame once here.
    v = quat_multiply(quat_conjugate(q0), q1)[:, 1:]
    sin_half = np.linalg.norm(v, axis=1)
    axis = np.where((sin_half > 0)[:, None], v / np.where(sin_half > 0, sin_half, 1.0)[:, None],
                    np.array([1.0, 0.0, 0.0]))
    local = quat_rotate(quat_conjugate(q0), tab["dt"])
    t_par = np.sum(local * axis, axis=1, keepdims=True) * axis
    t_perp = local - t_par
    tab.update(par=quat_rotate(q0, t_par), perp=quat_rotate(q0, t_perp),
               cross=quat_rotate(q0, np.cross(axis, t_perp)), screw=True)
    tab["bounded"] = _bounded(tab, ("t0", "par", "perp", "cross", "s0", "ds"))
    return tab


def screw_plain(keys: Keys, q: Query, out_t, out_r, out_s) -> None:
    """ScLERP σ0(σ0⁻¹σ1)^u per sample: slerped rotation, translation along the screw."""
    q0, q1 = keys.rotation[q.i0], keys.rotation[q.i1]
    t0, t1 = keys.translation[q.i0], keys.translation[q.i1]
    e = _unit_scale(t0, t1)[:, None]  # keys are sign-continuous: q0·q1 >= 0
    rot, t = sclerp_quat_translation(q0, np.ldexp(t0, -e), q1, np.ldexp(t1, -e), q.u)
    with np.errstate(over="ignore"):  # a screw path can leave the doubles; evaluate() refuses that
        out_t[...] = np.ldexp(t, e)
    out_r[...] = rot
    out_s[...] = lerp_keys(keys.scale, q)


class Screw(IntervalMethod):
    name = "screw"
    summary = "ScLERP, constant-speed screw motion (translation along the screw)"
    table, plain = staticmethod(screw_table), staticmethod(screw_plain)


class Dlb(Method):
    name = "dlb"
    summary = "normalised linear blend of the keys' unit dual quaternions"
    short_arcs = True

    def evaluate(self, keys, query, out_t, out_r, out_s, out_e=None):
        t0, t1 = keys.translation[query.i0], keys.translation[query.i1]
        e = _unit_scale(t0, t1)[:, None]
        dq0 = dq_from_quat_translation(keys.rotation[query.i0], np.ldexp(t0, -e))
        dq1 = dq_from_quat_translation(keys.rotation[query.i1], np.ldexp(t1, -e))
        rot, t = quat_translation_from_dq(dq_normalize(lerp(dq0, dq1, query.u)))
        with np.errstate(over="ignore"):
            out_t[...] = np.ldexp(t, e)
        out_r[...] = rot
        out_s[...] = lerp_keys(keys.scale, query)
        keys_at_ends(keys, query, out_t, out_r, out_s, start=True)  # the dual-quaternion round trip loses last bits
