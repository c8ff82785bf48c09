"""The interface every interpolation method implements (SPEC §6).

A method sees the **whole key arrays** of all tracks at once (:class:`Keys`,
the tracks' keys concatenated) and a :class:`Query` naming, for every sample
of every track, the bracketing keys ``i0``, ``i1``, the local parameter ``u``
in [0, 1], the track's first/last key index (so methods that need neighbours,
such as splines, reach them without crossing into another track), the
sample's time ``t`` and its ``track``.

A method is a :class:`Method` object: it declares what it needs and
guarantees as class attributes, builds its per-key tables once in
:meth:`Method.prepare` and writes samples into caller-owned buffers in
:meth:`Method.evaluate`.  ``keybake.evaluate`` and ``keybake.resample`` read
the declarations, never the method's name.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..model import track_euler
from ..quaternion import quat_make_continuous

__all__ = ["Method", "Keys", "Query", "build_keys", "build_query", "build_sorted_query", "key_crossings", "Scratch",
           "lerp", "lerp_keys", "keys_at_ends", "unit", "output_buffers"]


@dataclass(frozen=True)
class Keys:
    """All tracks' keys, concatenated along axis 0 (K keys in all).

    times (K,) time codes; translation (K, 3); rotation (K, 4) unit, w first,
    sign-continuous within each track; scale (K, 3); euler (K, 3) degrees
    (authored, or unwrapped from the quaternions in XYZ order; zeros when the
    method does not declare ``needs_euler``); order (K,) Euler order of each
    key; offsets (tracks + 1,): track j owns keys offsets[j]:offsets[j+1];
    tracks: the Track objects (so a method can reach ``track.origin``).
    :func:`build_keys` makes every array float64 (offsets intp) and C-contiguous;
    methods rely on it and do not cast again.
    """

    times: np.ndarray
    translation: np.ndarray
    rotation: np.ndarray
    scale: np.ndarray
    euler: np.ndarray
    order: np.ndarray
    offsets: np.ndarray
    tracks: tuple = ()

    def next_index(self) -> np.ndarray:
        """(K,) the key after each key inside its track (itself for a track's last key)."""
        nxt = np.arange(1, len(self.times) + 1, dtype=np.intp)
        last = self.offsets[1:] - 1
        nxt[last[last >= 0]] = last[last >= 0]
        return nxt


@dataclass(frozen=True)
class Query:
    """Where each of M samples falls.

    i0, i1 (M,) global indices of the bracketing keys; u (M,) in [0, 1];
    first, last (M,) global index of the sample's track's first and last key;
    t (M,) the sample's time code after extrapolation; track (M,) its track
    index (into ``Keys.tracks``).
    """

    i0: np.ndarray
    i1: np.ndarray
    u: np.ndarray
    first: np.ndarray
    last: np.ndarray
    t: np.ndarray
    track: np.ndarray


def key_crossings(query: Query):
    """For a Query from :func:`build_sorted_query`: the (c,) samples in another interval than the one before (same track).

    Such a Query brackets by construction (``i1`` is the key after ``i0`` in
    its track, ``i0`` non-decreasing), so a method may skip checking it.
    None for any other Query (also one rebuilt from its fields).
    """
    return query.__dict__.get("_crossings")


class Method:
    """An interpolation method: declarations plus ``prepare`` and ``evaluate``.

    Subclass it, set the class attributes, implement :meth:`prepare` (optional)
    and :meth:`evaluate`, and register an instance with
    :func:`keybake.methods.register_method`.

    Attributes
    ----------
    name : str
        What users type (``--method slerp``, ``method="slerp"``).
    summary : str
        One line for ``--help`` and the docs.
    needs_euler : bool
        :meth:`prepare`/:meth:`evaluate` read ``Keys.euler``/``Keys.order``;
        when False those are not derived (zeros / "XYZ").
    produces_euler : bool
        :meth:`evaluate` fills ``out_e`` (degrees, the track's order); a baked
        track with an authored Euler order keeps them.
    trusted : bool
        The output is finite unit quaternions by construction, so baked
        tracks skip per-track validation (:meth:`Track.from_computed`).
        Non-finite output is refused either way.
    continuity : int
        C^k at the keys (slerp 0, squad 1, cubic 2).
    short_arcs : bool
        Two samples inside one key interval are never more than a half turn
        apart (``q·q' >= 0``; slerp, nlerp, screw, dlb, step), so the
        output's sign continuity needs checking only where samples cross a key.
    """

    name: str = ""
    summary: str = ""
    needs_euler: bool = False
    produces_euler: bool = False
    trusted: bool = True
    continuity: int = 0
    short_arcs: bool = False

    def prepare(self, keys: Keys) -> object:
        """Per-key or per-interval tables, built once per ``keybake.evaluate`` call (default: the keys themselves)."""
        return keys

    def evaluate(self, state, query: Query, out_t, out_r, out_s, out_e=None) -> None:
        """Write the M samples of ``query`` into the buffers.

        Parameters
        ----------
        state : object
            What :meth:`prepare` returned for the same keys.
        query : Query
        out_t : ndarray, shape (M, 3)
        out_r : ndarray, shape (M, 4)
            Unit quaternions, w first (any sign; the caller makes them continuous).
        out_s : ndarray, shape (M, 3)
        out_e : ndarray, shape (M, 3), optional
            Given when ``produces_euler``: Euler angles in degrees.
        """
        raise NotImplementedError

    def finite_output(self, state) -> bool:
        """True when the output for these keys is finite by construction (the caller then skips its scan for NaN/Inf).

        Default False: every baked sample is checked.
        """
        return False

    def derivative(self, state, query: Query, order: int):
        """Optional: (linear (M, 3), angular (M, 3)) ``order``-th time derivatives per time code."""
        raise NotImplementedError

    def __repr__(self) -> str:
        return f"<{type(self).__name__} {self.name!r}>"


def build_keys(tracks, *, euler: bool = True) -> Keys:
    """Concatenate the keys of ``tracks`` (sign-continuous rotations per track).

    ``euler=False`` skips deriving Euler angles (``Keys.euler`` is then zeros
    and ``order`` "XYZ"), for methods that do not declare ``needs_euler``.
    """
    tracks = tuple(tracks)
    eulers = [track_euler(t) if euler else (None, "XYZ") for t in tracks]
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
        tracks=tracks,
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
    js = list(range(len(local_times)) if tracks is None else tracks)
    i0s, i1s, us = [], [], []
    for j, t in zip(js, local_times):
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
        i0 += lo
        i0s.append(i0)
        i1s.append(i1 + lo if i1 is not i0 else i0)
        us.append(u)
    cat = lambda a, dt: (a[0] if len(a) == 1 else np.concatenate(a)) if a else np.zeros(0, dt)  # noqa: E731
    # per-sample track index, first and last key: one repeat each, not one array per track
    js = np.asarray(js, dtype=np.intp)
    sizes = [len(t) for t in local_times]
    track = np.repeat(js, sizes)
    return Query(cat(i0s, np.intp), cat(i1s, np.intp), cat(us, float), np.repeat(keys.offsets[js], sizes),
                 np.repeat(keys.offsets[js + 1] - 1, sizes), cat([np.asarray(t, np.float64) for t in local_times], float),
                 track)


class Scratch:
    """Work arrays reused from block to block of one evaluation (views of their first M rows).

    Every fresh temporary of a block-sized array is a fresh allocation that
    the C library may hand back to the kernel when freed, so the next block
    page-faults it in again: reusing the same arrays through ``out=``
    arguments keeps a bake's temporaries to one block's worth of pages.
    A view is valid until the next :meth:`get` of the same name.
    """

    def __init__(self):
        self._arrays, self._kept = {}, {}

    def keep(self, name: str, make):
        """``make()``, computed on the first call for ``name`` and kept (a table shared by every block)."""
        if name not in self._kept:
            self._kept[name] = make()
        return self._kept[name]

    def get(self, name: str, m: int, width: int | None = None, dtype=np.float64) -> np.ndarray:
        """The first ``m`` rows of work array ``name``, shape (m,) or (m, width)."""
        shape = (m,) if width is None else (m, width)
        a = self._arrays.get(name)
        if a is None or a.shape[0] < m or a.shape[1:] != shape[1:] or a.dtype != dtype:
            a = self._arrays[name] = np.empty(shape, dtype)
        return a[:m]


def build_sorted_query(keys: Keys, times, j0: int, j1: int, scratch: Scratch) -> Query:
    """:func:`build_query` of tracks ``j0:j1`` at the same non-decreasing ``times`` held at the ends.

    Equal, bit for bit, to ``build_query(keys, [extrapolate_times(times, first_j, last_j, "hold") …],
    range(j0, j1))`` for tracks of two keys or more, but brackets by searching
    each *key* among the sorted times (keys ≪ samples) instead of each sample
    among the keys, and writes into ``scratch`` (the Query's arrays are
    views, valid until the next call with the same scratch).  The Query also
    knows where samples cross a key (:func:`key_crossings`).

    Parameters
    ----------
    keys : Keys
    times : ndarray, shape (m,)
        Non-decreasing sample times (before the hold).
    j0, j1 : int
        The tracks, each with at least two keys.
    scratch : Scratch
    """
    off = keys.offsets
    lo, hi = int(off[j0]), int(off[j1])
    nb, m = j1 - j0, times.size
    size = nb * m
    # interval k (keys k, k+1; local to the block's keys) owns the samples in
    # [before[k], before[k+1]); a track's first interval also those before its
    # first key (held: u = 0), its last one those after its last key (u = 1)
    before = np.searchsorted(times, keys.times[lo:hi], side="left")
    starts, lasts = off[j0:j1] - lo, off[j0 + 1:j1 + 1] - lo - 1
    begin, end = before[:-1].copy(), before[1:].copy()
    begin[starts] = 0
    end[lasts - 1] = m
    end[lasts[:-1]] = begin[lasts[:-1]]  # no samples between one track's last key and the next track's first
    counts = end - begin
    i0 = np.repeat(np.arange(lo, hi - 1), counts)
    ends = np.cumsum(counts)[:-1]
    # a sample in another interval than the one before, same track (ends are sorted: unique by neighbours)
    ends = ends[(ends % m != 0) & (ends < size)]
    crossings = ends[np.r_[True, ends[1:] != ends[:-1]]] if ends.size else ends
    first, last = keys.times[off[j0:j1]], keys.times[off[j0 + 1:j1 + 1] - 1]
    t = scratch.get("t", size)
    for row, a, b in zip(t.reshape(nb, m), first, last):  # per track, as extrapolate_times clips (-0.0 stays -0.0)
        np.clip(times, a, b, out=row)
    k0 = keys.times[:-1]
    u = np.take(k0, i0, out=scratch.get("u", size), mode="clip")
    np.subtract(t, u, out=u)
    h = np.take(scratch.keep("widths", lambda: keys.times[1:] - k0), i0, out=scratch.get("h", size), mode="clip")
    np.divide(u, h, out=u)
    np.clip(u, 0.0, 1.0, out=u)
    per_track = lambda name, values: _fill_rows(scratch.get(name, size, dtype=np.intp), values, m)  # noqa: E731
    query = Query(i0, np.add(i0, 1, out=scratch.get("i1", size, dtype=np.intp)), u,
                  per_track("first", off[j0:j1]), per_track("last", off[j0 + 1:j1 + 1] - 1), t,
                  per_track("track", np.arange(j0, j1)))
    object.__setattr__(query, "_crossings", crossings)  # not a field: a Query rebuilt from its fields is checked again
    return query


def _fill_rows(out, values, m):
    """``out`` (len(values)·m,) holding each of ``values`` m times in a row."""
    out.reshape(len(values), m)[:] = values[:, None]
    return out


def lerp(a0, a1, u):
    """``a0 + u (a1 − a0)`` row-wise, finite for any finite keys, exactly ``a1`` at u = 1.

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
    out = np.clip(out, np.minimum(a0, a1), np.maximum(a0, a1))
    ends = u[:, 0] >= 1.0  # a0 + 1·(a1 − a0) is not always a1: the end key, bit for bit
    if ends.any():
        out[ends] = a1[ends]
    return out


def lerp_keys(a, q: Query):
    """:func:`lerp` of the per-key rows ``a`` (K, w) between each sample's bracketing keys."""
    return lerp(a[q.i0], a[q.i1], q.u)


def keys_at_ends(keys: Keys, q: Query, out_t, out_r, out_s, *, start: bool = False) -> None:
    """Samples at u = 1 (a track's last key, and held past it), and at u = 0 if ``start``, get the keys bit for bit.

    A method whose closed form only reaches its keys up to rounding (a
    dual-quaternion round trip, spline polynomials whose terms cancel when
    keys are an ulp apart) calls this after filling its buffers, so a bake
    always passes through the keys it was given.  Samples at an interior key
    bracket with that key as i0 (u = 0).
    """
    ends = [(q.u >= 1.0, q.i1)] + ([(q.u <= 0.0, q.i0)] if start else [])
    for at_key, index in ends:
        if at_key.any():
            k = index[at_key]
            # + 0.0: a key negated for sign continuity would print its zeros as -0.0
            out_t[at_key], out_r[at_key], out_s[at_key] = keys.translation[k], keys.rotation[k] + 0.0, keys.scale[k]


def unit(v):
    """Rows of ``v`` scaled to length 1."""
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def output_buffers(*shapes) -> list:
    """``np.empty`` arrays of ``shapes`` for a bake's output, backed by ordinary (4 KiB) pages.

    numpy asks the kernel for transparent huge pages on every allocation of
    4 MiB or more; the first touch of fresh huge pages can trigger direct
    compaction, which in a fresh process (a CLI run) cost 0.55 s of CPU for
    240 MB of output against 0.08 s with ordinary pages (bench/kernels.py).
    Warm processes that already hold free huge pages lose ~0.03 s.  Only the
    allocation changes; the values written are the same.
    """
    try:
        from numpy._core.multiarray import _set_madvise_hugepage
    except ImportError:  # numpy < 2 or a build without it: plain allocation
        return [np.empty(s) for s in shapes]
    previous = _set_madvise_hugepage(False)
    try:
        return [np.empty(s) for s in shapes]
    finally:
        _set_madvise_hugepage(previous)
