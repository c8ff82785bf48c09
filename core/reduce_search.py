"""The key search behind :func:`keybake.reduce`: one level of a hierarchy at a time.

All tracks of one level (same depth) are reduced together, vectorised over
tracks and candidate keys.  A candidate segment is tested by evaluating the
method on a small track of its two end keys (plus the keys around them) at
the original key times between them, all candidates of a round in one call
(:func:`_pair_errors`).  :func:`search` first tries each whole track as one
segment, then walks the others greedily (:func:`greedy`: from each kept key
a reach close to the furthest one, pieces of :data:`CHUNK_KEYS` keys side by
side, each next candidate predicted from the errors measured so far), then
drops any kept key that can still go (:func:`merge`).
:func:`keybake.reduce_repair.repair` then measures the result.

The error measure is :meth:`keybake.reduce_level.Level.errors`.
"""
from __future__ import annotations

import numpy as np

from .hierarchy import soa_from_trs
from .methods import Keys, Query
from .reduce_level import Level

__all__ = ["search", "greedy", "merge", "track_errors", "POINTS_PER_CALL", "CHUNK_KEYS", "ACCEPT"]

#: Candidate points evaluated per method call: temporaries of this many doubles stay in the CPU's cache
#: (2**15 ran the search 1.5x faster than 2**18 on bench/reduce.py).
POINTS_PER_CALL = 1 << 15
#: Longest piece of a track the greedy search walks on its own (pieces run side by side; merge retests the seams).
CHUNK_KEYS = 256
#: A passing reach whose error is at least this share of the budget ends its walk: on smooth motion the
#: error grows as the square of the length, so one key further would fail (about (L+1)²/L² worse).
ACCEPT = 0.9
#: Largest factor by which a prediction lengthens the last passing reach.
GROW = 4.0
#: Sampled points of the cheap first test of a whole track as one segment (the full test follows a pass).
WHOLE_PRETEST = 33
#: Sampled points of the cheap first test of a merge (most merges fail, and fail at a few points already).
MERGE_PRETEST = 9


def _pair_errors(level: Level, a, b, before=None, after=None, at_most=None) -> np.ndarray:
    """Largest error of each segment a[i] -> b[i] (global key indices) at the original key times between them.

    Each segment is evaluated as a small track of its two keys plus the kept
    key ``before`` a and the key ``after`` b (default: the original
    neighbours; -1 for none), so a method that reads neighbouring keys (a
    spline) sees about the curve it will play; a method that does not is
    unaffected by them.  ``at_most``: test only that many key times, evenly
    spread, ends included (a cheap first look).
    """
    first, last = level.offsets[level.track_of[a]], level.offsets[level.track_of[a] + 1] - 1
    before = np.where(a > first, a - 1, -1) if before is None else before
    after = np.where(b < last, b + 1, -1) if after is None else after
    counts = b - a + 1 if at_most is None else np.minimum(b - a + 1, at_most)
    out = np.empty(len(a))
    ends = np.cumsum(counts)
    lo = 0
    while lo < len(a):
        hi = int(np.searchsorted(ends, (ends[lo - 1] if lo else 0) + POINTS_PER_CALL, side="right"))
        hi = max(hi, lo + 1)
        out[lo:hi] = _pair_errors_block(level, a[lo:hi], b[lo:hi], before[lo:hi], after[lo:hi], counts[lo:hi])
        lo = hi
    return out


def _windows(a, b, before, after):
    """Global key indices of each candidate's small track [before?, a, b, after?], its offsets and a/b slots."""
    has_before, has_after = before >= 0, after >= 0
    counts = 2 + has_before + has_after
    offsets = np.concatenate([[0], np.cumsum(counts)]).astype(np.intp)
    slot_a = offsets[:-1] + has_before
    idx = np.empty(int(offsets[-1]), dtype=np.intp)
    idx[offsets[:-1][has_before]] = before[has_before]
    idx[slot_a] = a
    idx[slot_a + 1] = b
    idx[slot_a[has_after] + 2] = after[has_after]
    return idx, offsets, slot_a


def _segment_keys(level: Level, a, b, before, after) -> tuple[Keys, np.ndarray]:
    """The candidates' small tracks as one :class:`Keys` (sign-continuous), and each one's slot of key a."""
    idx, offsets, slot_a = _windows(a, b, before, after)
    k = level.keys
    rot = k.rotation[idx]
    for step in range(1, 4):  # the reduced track is made sign-continuous between its kept keys
        at = offsets[:-1] + step
        at = at[at < offsets[1:]]
        flip = np.einsum("ij,ij->i", rot[at], rot[at - 1]) < 0
        rot[at[flip]] *= -1.0
    track = level.track_of[a]
    keys = Keys(times=k.times[idx], translation=k.translation[idx], rotation=rot, scale=k.scale[idx],
                euler=k.euler[idx], order=k.order[idx], offsets=offsets, tracks=tuple(k.tracks[j] for j in track))
    return keys, slot_a


def _pair_errors_block(level: Level, a, b, before, after, counts) -> np.ndarray:
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    cand = np.repeat(np.arange(len(a)), counts)
    j = np.arange(int(counts.sum())) - starts[cand]
    span = (b - a)[cand]
    key = a[cand] + j * span // np.maximum(counts[cand] - 1, 1)  # every key when counts = b - a + 1
    keys, slot_a = _segment_keys(level, a, b, before, after)
    t0, t1 = level.times[a], level.times[b]
    tk = level.times[key]
    u = np.clip((tk - t0[cand]) / (t1 - t0)[cand], 0.0, 1.0)
    i0 = slot_a[cand]
    query = Query(i0=i0, i1=i0 + 1, u=u, first=keys.offsets[:-1][cand], last=keys.offsets[1:][cand] - 1, t=tk,
                  track=cand)
    p = len(u)
    out_t, out_r, out_s = np.empty((p, 3)), np.empty((p, 4)), np.empty((p, 3))
    out_e = np.empty((p, 3)) if level.method.produces_euler else None
    with np.errstate(over="ignore", invalid="ignore"):
        level.method.evaluate(level.method.prepare(keys), query, out_t, out_r, out_s, out_e)
        err = level.errors(soa_from_trs(out_t, out_r, out_s), level.track_of[a][cand], level.grid_index[key])
    err = np.where(np.isfinite(err), err, np.inf)
    return np.maximum.reduceat(err, starts)


def search(level: Level, chunk: int = None) -> np.ndarray:
    """Keys to keep, (K,) bool: :func:`greedy` over chunks, then :func:`merge` across their seams."""
    chunk = CHUNK_KEYS if chunk is None else chunk
    # first each whole track as one segment: constant and linear tracks settle in one test, and a
    # method whose long segments fit better than its short ones (an eased curve) is not cut short;
    # a sampled look first, so a moving track costs a few points, not one per key
    first, last = level.offsets[:-1], level.offsets[1:] - 1
    open_ = np.flatnonzero(last - first > 1)
    whole = np.zeros(len(first), dtype=bool)
    if open_.size:
        open_ = open_[_pair_errors(level, first[open_], last[open_], at_most=WHOLE_PRETEST) <= level.budget[open_]]
    if open_.size:
        whole[open_] = _pair_errors(level, first[open_], last[open_]) <= level.budget[open_]
    keep, seams = greedy(level, chunk, skip=whole)
    return merge(level, keep, stuck=~seams)


def _chunks(level: Level, chunk: int, skip):
    """Start and end key (global indices) of pieces of at most ``chunk`` intervals of each track not in ``skip``."""
    lo, hi = level.offsets[:-1], level.offsets[1:] - 1
    todo = ~skip & (hi > lo)
    lo, hi = lo[todo], hi[todo]
    pieces = -(-(hi - lo) // chunk)  # ceil
    piece = np.arange(int(pieces.sum())) - np.repeat(np.cumsum(pieces) - pieces, pieces)
    start = np.repeat(lo, pieces) + piece * chunk
    stop = np.minimum(start + chunk, np.repeat(hi, pieces))
    return start.astype(np.intp), stop.astype(np.intp)


def _next_candidate(a, good, e_good, bad, e_bad, stop, budget):
    """The next end to test between the furthest pass ``good`` and the nearest failure ``bad``.

    On smooth motion the error grows as the square of the reach, so its
    square root is about linear in the reach: the candidate is where that
    line meets the budget (from the bracket, or scaling the last pass by at
    most :data:`GROW` while no failure is known); a non-finite failure bisects.
    """
    root = np.sqrt(budget)
    rg = np.sqrt(np.maximum(e_good, 0.0))
    with np.errstate(divide="ignore", invalid="ignore"):
        rb = np.sqrt(e_bad)
        inside = good + (bad - good) * (root - rg) / (rb - rg)
        grown = a + (good - a) * np.minimum(np.where(rg > 0, root / rg, GROW), GROW)
    pick = np.where(bad <= stop, np.where(np.isfinite(rb), inside, 0.5 * (good + bad)), grown)
    pick = np.where(np.isfinite(pick), np.floor(pick), good + 1)
    return np.clip(pick.astype(np.intp), good + 1, np.minimum(bad - 1, stop))


def greedy(level: Level, chunk: int, skip=None) -> tuple[np.ndarray, np.ndarray]:
    """Far-reaching segments: from each kept key, an end as far as the budget allows.

    Every piece of at most ``chunk`` intervals (:func:`_chunks`) advances at
    once; each round tests one candidate end per piece, all pieces'
    candidates in one :func:`_pair_errors` call.  A segment's first
    candidate is as long as the piece's previous segment (smooth motion
    changes slowly); the next ones are predicted from the errors measured
    (:func:`_next_candidate`).  A segment ends at its furthest pass when the
    next key is known to fail, or when the pass used :data:`ACCEPT` of the
    budget.  Returns ``keep`` (K,) and ``seams`` (K,), the pieces' inner
    boundaries (kept by construction; :func:`merge` retests them).  Tracks
    marked in ``skip`` (tracks,) keep only their end keys.
    """
    k = len(level.times)
    keep = np.zeros(k, dtype=bool)
    keep[level.offsets[:-1]] = True
    keep[level.offsets[1:] - 1] = True
    start, stop = _chunks(level, chunk, np.zeros(len(level.tracks), bool) if skip is None else skip)
    seams = np.zeros(k, dtype=bool)
    seams[start] = True
    seams[level.offsets[:-1]] = False
    keep[start] = True
    a = start.copy()                                 # current segment start of each piece
    budget = level.budget[level.track_of[start]] if len(start) else np.zeros(0)
    good, e_good, tested = np.minimum(a + 1, stop), np.zeros(len(a)), np.zeros(len(a), bool)
    bad, e_bad = stop + 1, np.full(len(a), np.inf)   # nearest end known to fail (none: past the piece)
    cand = np.minimum(a + 4, stop)
    while True:
        active = np.flatnonzero(a < stop)
        if active.size == 0:
            return keep, seams
        g = good[active]
        settle = (g >= stop[active]) | (bad[active] - g <= 1) | (tested[active] & (e_good[active] >= ACCEPT * budget[active]))
        idx = active[~settle]
        if idx.size:
            c = cand[idx]
            e = _pair_errors(level, a[idx], c)
            ok = e <= budget[idx]
            good[idx[ok]], e_good[idx[ok]], tested[idx[ok]] = c[ok], e[ok], True
            bad[idx[~ok]], e_bad[idx[~ok]] = c[~ok], e[~ok]
            cand[idx] = _next_candidate(a[idx], good[idx], e_good[idx], bad[idx], e_bad[idx], stop[idx], budget[idx])
        done = active[settle]
        end = good[done]
        keep[end] = True
        length = end - a[done]
        a[done] = end
        good[done], e_good[done], tested[done] = np.minimum(end + 1, stop[done]), 0.0, False
        bad[done], e_bad[done] = stop[done] + 1, np.inf
        cand[done] = np.clip(end + length, good[done] + 1, stop[done])  # as long as this segment


def merge(level: Level, keep, stuck) -> np.ndarray:
    """Drop kept keys while any can go: bottom-up, every other kept key per round.

    Each round tests the kept keys of one parity of rank (so no two tested
    keys are neighbours) that are not ``stuck``, by evaluating the segment
    between their kept neighbours.  A key that fails is stuck until a
    neighbour of it is dropped.
    """
    keep = keep.copy()
    stuck = stuck.copy()
    ends = np.zeros(len(keep), dtype=bool)
    ends[level.offsets[:-1]] = True
    ends[level.offsets[1:] - 1] = True
    parity = 0
    idle = 0
    while idle < 2:
        kept = np.flatnonzero(keep)
        movable = ~ends[kept] & ~stuck[kept]
        if not movable.any():
            break
        first = np.searchsorted(kept, level.offsets[:-1])  # rank 0 of each track in ``kept``
        rank = np.arange(len(kept)) - first[level.track_of[kept]]
        ci = np.flatnonzero(movable & (rank % 2 == parity))
        parity ^= 1
        idle = idle + 1 if ci.size == 0 else 0
        if ci.size == 0:
            continue
        a, c, b = kept[ci - 1], kept[ci], kept[ci + 1]
        trk = level.track_of[c]
        before = np.where(rank[ci] >= 2, kept[np.maximum(ci - 2, 0)], -1)
        nxt = kept[np.minimum(ci + 2, len(kept) - 1)]
        after = np.where((ci + 2 < len(kept)) & (level.track_of[nxt] == trk), nxt, -1)
        ok = _pair_errors(level, a, b, before, after, at_most=MERGE_PRETEST) <= level.budget[trk]
        ok[ok] = _pair_errors(level, a[ok], b[ok], before[ok], after[ok]) <= level.budget[trk[ok]]
        keep[c[ok]] = False
        stuck[c[~ok]] = True
        stuck[a[ok]] = False  # their segments changed: test them again
        stuck[b[ok]] = False
    return keep


def track_errors(level: Level, keep, at_most=None) -> np.ndarray:
    """Largest error (tracks,) of each track's kept segments at the original key times (``at_most`` of them
    per segment, evenly spread: a cheaper look), as the search measures."""
    kept = np.flatnonzero(keep)
    out = np.zeros(len(level.tracks))
    if kept.size < 2:
        return out
    trk = level.track_of[kept]
    seg = np.flatnonzero(trk[1:] == trk[:-1])  # kept[seg] -> kept[seg + 1]
    before = np.where((seg >= 1) & (trk[np.maximum(seg - 1, 0)] == trk[seg]), kept[np.maximum(seg - 1, 0)], -1)
    nxt = np.minimum(seg + 2, len(kept) - 1)
    after = np.where((seg + 2 < len(kept)) & (trk[nxt] == trk[seg]), kept[nxt], -1)
    err = _pair_errors(level, kept[seg], kept[seg + 1], before, after, at_most=at_most)
    np.maximum.at(out, trk[seg], err)
    return out
