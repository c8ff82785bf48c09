"""Interpolation methods behind one interface (SPEC §6).

Every method sees the **whole key arrays** of all tracks at once
(:class:`Keys`, the tracks' keys concatenated) and a :class:`Query` naming,
for every sample of every track, the bracketing keys ``i0``, ``i1``, the
local parameter ``u`` in [0, 1] and the track's first/last key index (so
methods that need neighbours, such as splines, can reach them without
crossing into another track).  A method returns translation (m, 3), rotation
(m, 4), scale (m, 3) and Euler angles (m, 3) or None.

Register a new method with :func:`register_method`.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from .dualquat import dq_from_quat_translation, dq_normalize, quat_translation_from_dq, sclerp_quat_translation
from .euler import euler_from_quat, quat_from_euler
from .quaternion import quat_conjugate, quat_multiply, quat_make_continuous, quat_rotate, quat_slerp, SLERP_EPS
from .errors import KeybakeError

__all__ = ["Keys", "Query", "METHODS", "register_method", "build_keys", "build_query"]



@dataclass(frozen=True)
class Keys:
    """All tracks' keys, concatenated along axis 0 (K keys in all).

    times (K,), translation (K, 3), rotation (K, 4) sign-continuous within each
    track, scale (K, 3), euler (K, 3) degrees (authored, or unwrapped from the
    quaternions in XYZ order), order (K,) Euler order of each key, offsets
    (tracks + 1,) where track j owns keys offsets[j]:offsets[j+1].
    """

    times: np.ndarray
    translation: np.ndarray
    rotation: np.ndarray
    scale: np.ndarray
    euler: np.ndarray
    order: np.ndarray
    offsets: np.ndarray
    #: Per-interval tables of the fast methods, built once per Keys.
    cache: dict = field(default_factory=dict, compare=False, repr=False)

    def next_index(self) -> np.ndarray:
        """(K,) the key after each key inside its track (itself for a track's last key)."""
        nxt = self.cache.get("next")
        if nxt is None:
            nxt = np.arange(1, len(self.times) + 1, dtype=np.intp)
            last = self.offsets[1:] - 1
            nxt[last[last >= 0]] = last[last >= 0]
            self.cache["next"] = nxt
        return nxt


@dataclass(frozen=True)
class Query:
    """Where each of M samples falls: keys i0, i1 (global indices), u (M,)."""

    i0: np.ndarray
    i1: np.ndarray
    u: np.ndarray
    first: np.ndarray
    last: np.ndarray


def _track_euler(track):
    if track.euler is not None:
        return track.euler, track.euler_order
    angles = euler_from_quat(track.rotation, "XYZ")
    return np.unwrap(angles, period=360.0, axis=0), "XYZ"


#: Methods that never look at Keys.euler / Keys.order (build_keys may skip them).
NO_EULER_METHODS = frozenset({"slerp", "nlerp", "screw", "dlb"})


def build_keys(tracks, *, euler: bool = True) -> Keys:
    """Concatenate the keys of ``tracks`` (sign-continuous rotations per track).

    ``euler=False`` skips deriving Euler angles (``Keys.euler`` is then zeros
    and ``order`` "XYZ"), for the methods in :data:`NO_EULER_METHODS`.
    """
    eulers = [_track_euler(t) if euler else (None, "XYZ") for t in tracks]
    counts = [t.key_count for t in tracks]
    cat = lambda arrays, width: np.concatenate(arrays) if arrays else np.zeros((0, width))  # noqa: E731
    return Keys(
        times=cat([t.times for t in tracks], 0) if tracks else np.zeros(0),
        translation=cat([t.translation for t in tracks], 3),
        rotation=cat([quat_make_continuous(t.rotation) for t in tracks], 4),
        scale=cat([t.scale for t in tracks], 3),
        euler=cat([e for e, _ in eulers], 3) if euler else np.zeros((sum(counts), 3)),
        order=np.repeat(np.array([o for _, o in eulers] or ["XYZ"], dtype=object), counts) if tracks else np.zeros(0, object),
        offsets=np.concatenate([[0], np.cumsum(counts)]).astype(np.intp),
    )


def build_query(keys: Keys, local_times, tracks=None) -> Query:
    """Bracket each track's (already extrapolated) sample times.

    Parameters
    ----------
    keys : Keys
    local_times : list of ndarray
        One array of sample times per track, inside that track's key range.
    tracks : sequence of int, optional
        The track index of each entry of ``local_times`` (default 0, 1, …),
        so a block of tracks can be bracketed on its own.
    """
    i0s, i1s, us, firsts, lasts = [], [], [], [], []
    for j, t in zip(range(len(local_times)) if tracks is None else tracks, local_times):
        lo, hi = int(keys.offsets[j]), int(keys.offsets[j + 1])
        kt = keys.times[lo:hi]
        if hi - lo == 1:
            i0 = np.zeros(t.shape, np.intp)
            i1, u = i0, np.zeros(t.shape)
        else:
            i0 = np.searchsorted(kt, t, side="right")
            i0 -= 1
            np.clip(i0, 0, hi - lo - 2, out=i0)
            i1 = i0 + 1
            k0 = kt[i0]
            u = np.clip((t - k0) / (kt[i1] - k0), 0.0, 1.0)
        i0s.append(i0 + lo)
        i1s.append(i1 + lo)
        us.append(u)
        firsts.append(np.full(t.shape, lo, np.intp))
        lasts.append(np.full(t.shape, hi - 1, np.intp))
    cat = lambda a, dt: (a[0] if len(a) == 1 else np.concatenate(a)) if a else np.zeros(0, dt)  # noqa: E731
    return Query(cat(i0s, np.intp), cat(i1s, np.intp), cat(us, float), cat(firsts, np.intp), cat(lasts, np.intp))


def lerp(a0, a1, u):
    """``a0 + u (a1 − a0)`` row-wise, finite for any finite keys.

    Where the difference overflows (1e308 and −1e308: ends of opposite
    sign), ``(1 − u) a0 + u a1`` is used instead, which cannot; the result is
    clipped into ``[min(a0, a1), max(a0, a1)]`` so rounding never leaves the
    segment (or the range of doubles).
    """
    u = u[:, None]
    with np.errstate(over="ignore", invalid="ignore"):
        out = a0 + u * (a1 - a0)
        bad = ~np.isfinite(out)
        if bad.any():
            out = np.where(bad, (1.0 - u) * a0 + u * a1, out)
    return np.clip(out, np.minimum(a0, a1), np.maximum(a0, a1))


def _lerp(a, i0, i1, u):
    return lerp(a[i0], a[i1], u)


def _unit_scale(t0, t1):
    """Power-of-two exponents ``e`` per row with ``|t·2^-e| <= 1``: exact rescaling.

    Screw and dual-quaternion maths on translations near 1e308 would
    overflow; they are linear in the translation, so they run on
    ``t·2^-e`` and the result is scaled back by ``2^e``, which is exact.
    """
    biggest = np.maximum(np.abs(t0).max(axis=1), np.abs(t1).max(axis=1))
    return np.frexp(biggest)[1]


def _linear_ts(keys, q):
    return _lerp(keys.translation, q.i0, q.i1, q.u), _lerp(keys.scale, q.i0, q.i1, q.u)


def _unit(v):
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


# -- fast slerp / screw: precompute per key interval, gather once per sample --
#
# Interval i runs from key i to key next[i] (the Query's i1 for every sample
# whose i0 is i).  Each per-interval quantity is its own contiguous (K, w)
# array: numpy is several times slower on strided column views.


def _interval_table(keys: Keys, screw: bool) -> dict:
    """Per-interval arrays for slerp (and screw), cached on ``keys``."""
    name = "screw" if screw else "slerp"
    hit = keys.cache.get(name)
    if hit is not None:
        return hit
    nxt = keys.next_index()
    q0, q1 = keys.rotation, keys.rotation[nxt]
    t0, t1 = keys.translation, keys.translation[nxt]
    theta = 2.0 * np.arctan2(np.linalg.norm(q1 - q0, axis=1), np.linalg.norm(q1 + q0, axis=1))
    small = theta < SLERP_EPS
    inv_sin = np.where(small, 1.0, 1.0 / np.where(small, 1.0, np.sin(theta)))
    hit = dict(t0=t0, dt=t1 - t0, s0=keys.scale, ds=keys.scale[nxt] - keys.scale,
               a=q0 * inv_sin[:, None], b=q1 * inv_sin[:, None], theta=theta, inv_sin=inv_sin,
               small=small, any_small=bool(small.any()))
    if screw:
        # (R, t)^u translation = u·t∥ + sin(uθ)/sin θ · rot(axis, (u−1)θ) t⊥ in key i's frame
        # (θ = half the rotation angle = the slerp arc); rotated into the parent frame once here.
        v = quat_multiply(quat_conjugate(q0), q1)[:, 1:]
        sin_half = np.linalg.norm(v, axis=1)
        axis = np.where((sin_half > 0)[:, None], v / np.where(sin_half > 0, sin_half, 1.0)[:, None],
                        np.array([1.0, 0.0, 0.0]))
        local = quat_rotate(quat_conjugate(q0), t1 - t0)
        t_par = np.sum(local * axis, axis=1, keepdims=True) * axis
        t_perp = local - t_par
        hit.update(par=quat_rotate(q0, t_par), perp=quat_rotate(q0, t_perp),
                   cross=quat_rotate(q0, np.cross(axis, t_perp)))
    keys.cache[name] = hit
    return hit


def _fast_into(keys: Keys, q: Query, out_t, out_r, out_s, screw: bool) -> bool:
    """Evaluate slerp/screw into the given (m, 3/4/3) buffers; False if ``q`` is not a bracketing query."""
    tab = _interval_table(keys, screw)
    i0 = q.i0
    if not np.array_equal(keys.next_index()[i0], q.i1):
        return False
    take = lambda name: np.take(tab[name], i0, axis=0)  # noqa: E731
    u = q.u
    uc = u[:, None]
    np.multiply(take("ds"), uc, out=out_s)
    out_s += take("s0")
    theta = take("theta")
    ut = u * theta
    b = np.sin(ut)
    theta *= 1.0 - u  # now (1 - u)·θ
    a = np.sin(theta)
    sm = tab["small"][i0] if tab["any_small"] else None
    if sm is not None and not sm.any():
        sm = None
    np.multiply(take("a"), a[:, None], out=out_r)
    g = take("b")
    g *= b[:, None]
    out_r += g
    if screw:
        ratio = b * take("inv_sin")
        if sm is not None:
            ratio[sm] = u[sm]
        np.multiply(take("par"), uc, out=out_t)
        g = take("perp")
        g *= (ratio * np.cos(theta))[:, None]
        out_t += g
        g = take("cross")
        g *= (ratio * a)[:, None]
        out_t -= g
        out_t += take("t0")
    else:
        np.multiply(take("dt"), uc, out=out_t)
        out_t += take("t0")
    if sm is not None:  # tiny arcs: normalised lerp (a, b hold the keys themselves there)
        us, ism = uc[sm], i0[sm]
        out_r[sm] = _unit((1.0 - us) * tab["a"][ism] + us * tab["b"][ism])
    return True


def _fast_method(screw: bool, fallback: Callable) -> Callable:
    def into(keys: Keys, q: Query, out_t, out_r, out_s):
        if not _fast_into(keys, q, out_t, out_r, out_s, screw):
            out_t[...], out_r[...], out_s[...], _ = fallback(keys, q)

    def method(keys: Keys, q: Query):
        m = len(q.u)
        out = np.empty((m, 3)), np.empty((m, 4)), np.empty((m, 3))
        into(keys, q, *out)
        return out + (None,)

    method.into = into
    method.__name__ = "method_screw" if screw else "method_slerp"
    method.__doc__ = fallback.__doc__
    return method


def _method_slerp_plain(keys: Keys, q: Query):
    """Slerp rotation (nlerp below SLERP_EPS), linear translation and scale."""
    t, s = _linear_ts(keys, q)
    return t, quat_slerp(keys.rotation[q.i0], keys.rotation[q.i1], q.u, shortest_path=False), s, None


def method_nlerp(keys: Keys, q: Query):
    t, s = _linear_ts(keys, q)
    return t, _unit(_lerp(keys.rotation, q.i0, q.i1, q.u)), s, None


def _method_screw_plain(keys: Keys, q: Query):
    """ScLERP σ0(σ0⁻¹σ1)^u: slerped rotation, translation along the screw."""
    q0, q1 = keys.rotation[q.i0], keys.rotation[q.i1]
    t0, t1 = keys.translation[q.i0], keys.translation[q.i1]
    e = _unit_scale(t0, t1)[:, None]  # keys are sign-continuous: q0·q1 >= 0
    rot, t = sclerp_quat_translation(q0, np.ldexp(t0, -e), q1, np.ldexp(t1, -e), q.u)
    with np.errstate(over="ignore"):  # a screw path can leave the doubles; evaluate() refuses that
        t = np.ldexp(t, e)
    return t, rot, _lerp(keys.scale, q.i0, q.i1, q.u), None


def method_dlb(keys: Keys, q: Query):
    """Normalised linear blend of the keys' unit dual quaternions."""
    t0, t1 = keys.translation[q.i0], keys.translation[q.i1]
    e = _unit_scale(t0, t1)[:, None]
    dq0 = dq_from_quat_translation(keys.rotation[q.i0], np.ldexp(t0, -e))
    dq1 = dq_from_quat_translation(keys.rotation[q.i1], np.ldexp(t1, -e))
    rot, t = quat_translation_from_dq(dq_normalize(lerp(dq0, dq1, q.u)))
    with np.errstate(over="ignore"):
        t = np.ldexp(t, e)
    return t, rot, _lerp(keys.scale, q.i0, q.i1, q.u), None


def method_euler(keys: Keys, q: Query):
    """Linear in the Euler angles of each track's own order (keeps multi-turn spins)."""
    t, s = _linear_ts(keys, q)
    angles = _lerp(keys.euler, q.i0, q.i1, q.u)
    rot = np.empty((len(q.u), 4))
    orders = keys.order[q.i0]
    for order in np.unique(orders) if len(orders) else ():
        mask = orders == order
        rot[mask] = quat_from_euler(angles[mask], order)
    return t, rot, s, angles


def method_step(keys: Keys, q: Query):
    """The value of the key at or before the sample."""
    i = np.where(q.u >= 1.0, q.i1, q.i0)
    return keys.translation[i], keys.rotation[i], keys.scale[i], keys.euler[i]


method_slerp = _fast_method(False, _method_slerp_plain)
method_screw = _fast_method(True, _method_screw_plain)

METHODS: dict[str, Callable] = {
    "slerp": method_slerp,
    "nlerp": method_nlerp,
    "screw": method_screw,
    "dlb": method_dlb,
    "euler": method_euler,
    "step": method_step,
}


def register_method(name: str, fn: Callable) -> None:
    """Add an interpolation method ``fn(keys, query) -> (t, r, s, euler_or_None)``."""
    METHODS[name] = fn


def get_method(name: str) -> Callable:
    try:
        return METHODS[name]
    except KeyError:
        raise KeybakeError(f"expected one of {', '.join(METHODS)}, got {name!r}", where="--method") from None

