"""Methods that interpolate each channel on its own: slerp, nlerp, euler, step.

Slerp has a fast path: per key interval it precomputes the arc and the
weights' constant factors (:func:`interval_table`, its ``prepare`` state) and
gathers them once per sample (:func:`evaluate_intervals`); screw builds on
the same table (:mod:`keybake.methods.screw`).
"""
from __future__ import annotations

import numpy as np

from ..euler import quat_from_euler
from ..quaternion import SLERP_EPS, quat_slerp
from .base import Keys, Method, Query, Scratch, key_crossings, keys_at_ends, lerp_keys, unit

__all__ = ["Slerp", "Nlerp", "Euler", "Step", "IntervalMethod", "interval_table", "evaluate_intervals", "slerp_plain"]


# -- fast slerp / screw: precompute per key interval, gather once per sample --
#
# Interval i runs from key i to key next[i] (the Query's i1 for every sample
# whose i0 is i).  Each per-interval quantity is its own contiguous (K, w)
# array: numpy is several times slower on strided column views.


def interval_table(keys: Keys) -> dict:
    """Per-interval arrays of slerp (K rows each): the arc θ, 1/sin θ, the keys scaled by it, deltas."""
    nxt = keys.next_index()
    q0, q1 = keys.rotation, keys.rotation[nxt]
    t0, t1 = keys.translation, keys.translation[nxt]
    theta = 2.0 * np.arctan2(np.linalg.norm(q1 - q0, axis=1), np.linalg.norm(q1 + q0, axis=1))
    small = theta < SLERP_EPS
    inv_sin = np.where(small, 1.0, 1.0 / np.where(small, 1.0, np.sin(theta)))
    tab = dict(keys=keys, next=nxt, q0=q0, t0=t0, dt=t1 - t0, s0=keys.scale, ds=keys.scale[nxt] - keys.scale,
               a=q0 * inv_sin[:, None], b=q1 * inv_sin[:, None], theta=theta, inv_sin=inv_sin,
               small=small, any_small=bool(small.any()), screw=False)
    tab["bounded"] = _bounded(tab, ("t0", "dt", "s0", "ds"))
    return tab


#: Per-interval terms below this bound cannot overflow in a sample: slerp's
#: ``t0 + u·dt`` (and the screw's four translation terms, each at most its
#: term in size) stays far inside the doubles.
BOUND = 2.0 ** 1000


def _bounded(tab: dict, names) -> bool:
    """True if the tables ``names`` of ``tab`` are finite and below :data:`BOUND` (so every sample is finite)."""
    with np.errstate(invalid="ignore"):
        return all(bool(np.abs(tab[name]).max(initial=0.0) < BOUND) for name in names)


def evaluate_intervals(tab: dict, q: Query, out_t, out_r, out_s) -> bool:
    """Evaluate slerp (or screw, if ``tab["screw"]``) into the buffers; False if ``q`` is not a bracketing query.

    Every per-sample array is gathered into the output buffers or into work
    arrays of ``tab["scratch"]`` (reused by the next block, so a bake's
    temporaries never page-fault in again) and combined in place.
    """
    i0 = q.i0
    sorted_query = key_crossings(q) is not None  # brackets by construction
    if not sorted_query and not np.array_equal(tab["next"][i0], q.i1):
        return False
    m = len(i0)
    work = tab.setdefault("scratch", Scratch())
    g3, g4 = work.get("g3", m, 3), work.get("g4", m, 4)
    # mode="clip": np.take with out= and the default mode buffers the whole gather
    take = lambda name, out: np.take(tab[name], i0, axis=0, out=out, mode="clip")  # noqa: E731
    u = q.u
    uc = u[:, None]
    np.multiply(take("ds", out_s), uc, out=out_s)
    out_s += take("s0", g3)
    theta = take("theta", work.get("theta", m))
    ut = np.multiply(u, theta, out=work.get("ut", m))
    b = np.sin(ut, out=ut)
    theta *= np.subtract(1.0, u, out=work.get("a", m))  # now (1 - u)·θ
    a = np.sin(theta, out=work.get("a", m))
    sm = None
    if tab["any_small"] and (not sorted_query or tab["small"][i0[0]:i0[-1] + 1].any()):
        sm = tab["small"][i0]
        sm = sm if sm.any() else None
    np.multiply(take("a", out_r), a[:, None], out=out_r)
    g = take("b", g4)
    g *= b[:, None]
    out_r += g
    if tab["screw"]:
        ratio = np.multiply(b, take("inv_sin", work.get("ratio", m)), out=work.get("ratio", m))
        if sm is not None:
            ratio[sm] = u[sm]
        np.multiply(take("par", out_t), uc, out=out_t)
        g = take("perp", g3)
        g *= np.multiply(ratio, np.cos(theta, out=ut), out=ut)[:, None]
        out_t += g
        g = take("cross", g3)
        g *= np.multiply(ratio, a, out=ut)[:, None]
        out_t -= g
        out_t += take("t0", g3)
    else:
        np.multiply(take("dt", out_t), uc, out=out_t)
        out_t += take("t0", g3)
    if sm is not None:  # tiny arcs: normalised lerp (a, b hold the keys themselves there)
        us, ism = uc[sm], i0[sm]
        out_r[sm] = unit((1.0 - us) * tab["a"][ism] + us * tab["b"][ism])
    keys_at_ends(tab["keys"], q, out_t, out_r, out_s)  # t0 + 1·(t1 − t0) is not always t1
    return True


def _linear_ts(keys: Keys, q: Query, out_t, out_s) -> None:
    out_t[...] = lerp_keys(keys.translation, q)
    out_s[...] = lerp_keys(keys.scale, q)


def slerp_plain(keys: Keys, q: Query, out_t, out_r, out_s) -> None:
    """Slerp rotation (nlerp below SLERP_EPS), linear translation and scale, per sample."""
    _linear_ts(keys, q, out_t, out_s)
    out_r[...] = quat_slerp(keys.rotation[q.i0], keys.rotation[q.i1], q.u, shortest_path=False)


class IntervalMethod(Method):
    """slerp and screw: a per-interval table (``table(keys)``), the fast path, and the per-sample ``plain`` formula.

    The plain formula serves queries that do not bracket consecutive keys.
    """

    short_arcs = True
    table = plain = None

    def prepare(self, keys):
        return keys, self.table(keys)

    def evaluate(self, state, query, out_t, out_r, out_s, out_e=None):
        keys, tab = state
        if not evaluate_intervals(tab, query, out_t, out_r, out_s):
            self.plain(keys, query, out_t, out_r, out_s)

    def finite_output(self, state):
        return state[1]["bounded"]


class Slerp(IntervalMethod):
    name = "slerp"
    summary = "slerp on the short arc, translation and scale linear"
    table, plain = staticmethod(interval_table), staticmethod(slerp_plain)


class Nlerp(Method):
    name = "nlerp"
    summary = "normalised lerp of the quaternions, translation and scale linear"
    short_arcs = True

    def evaluate(self, keys, query, out_t, out_r, out_s, out_e=None):
        _linear_ts(keys, query, out_t, out_s)
        out_r[...] = unit(lerp_keys(keys.rotation, query))


class Euler(Method):
    name = "euler"
    summary = "linear in the Euler angles of the track's order (keeps multi-turn spins)"
    needs_euler = True
    produces_euler = True

    def evaluate(self, keys, query, out_t, out_r, out_s, out_e=None):
        _linear_ts(keys, query, out_t, out_s)
        angles = lerp_keys(keys.euler, query)
        orders = keys.order[query.i0]
        for order in np.unique(orders) if len(orders) else ():
            mask = orders == order
            out_r[mask] = quat_from_euler(angles[mask], order)
        if out_e is not None:
            out_e[...] = angles


class Step(Method):
    name = "step"
    summary = "the value of the key at or before the sample (held)"
    short_arcs = True
    needs_euler = True
    produces_euler = True

    def evaluate(self, keys, query, out_t, out_r, out_s, out_e=None):
        i = np.where(query.u >= 1.0, query.i1, query.i0)
        np.take(keys.translation, i, axis=0, out=out_t)
        np.take(keys.rotation, i, axis=0, out=out_r)
        np.take(keys.scale, i, axis=0, out=out_s)
        if out_e is not None:
            np.take(keys.euler, i, axis=0, out=out_e)
