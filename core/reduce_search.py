"""The key search behind :func:`keybake.reduce`: one level of a hierarchy at a time.

All tracks of one level (same depth) are reduced together, vectorised over
tracks and candidate keys.  A candidate segment is tested by evaluating the
method on a small track of its two end keys (plus the keys around them) at
every original key time between them, all candidates of a round in one
call (:func:`_pair_errors`).  :func:`search` first tries each whole track as
one segment, then walks the others greedily (:func:`greedy`: the furthest
reach from each kept key, pieces of :data:`CHUNK_KEYS` keys side by side),
then drops any kept key that can still go (:func:`merge`).  :func:`repair`
re-evaluates the whole reduced level with the real method at every checked
time (key times and midpoints) and puts back original keys around any time
beyond its budget, until none is: the bound is measured, not assumed.

The error measure is :meth:`keybake.reduce_level.Level.errors`.
"""
from __future__ import annotations

import numpy as np

from .errors import KeybakeError
from .hierarchy import soa_from_trs
from .methods import Keys, Query
from .reduce_level import Level

__all__ = ["search", "greedy", "merge", "repair", "POINTS_PER_CALL", "CHUNK_KEYS"]

#: Candidate points evaluated per method call, bounding temporaries (~200 B each).
POINTS_PER_CALL = 1 << 18
#: Longest piece of a track the greedy search walks on its own (pieces run side by side).
CHUNK_KEYS = 32


def _pair_errors(level: Level, a, b, before=None, after=None) -> np.ndarray:
    """Largest error of each segment a[i] -> b[i] (global key indices) at the original key times between them.

    Each segment is evaluated as a small track of its two keys plus the kept
    key ``before`` a and the key ``after`` b (default: the original
    neighbours; -1 for none), so a method that reads neighbouring keys (a
    spline) sees about the curve it will play; a method that does not is
    unaffected by them.
    """
    first, last = level.offsets[level.track_of[a]], level.offsets[level.track_of[a] + 1] - 1
    before = np.where(a > first, a - 1, -1) if before is None else before
    after = np.where(b < last, b + 1, -1) if after is None else after
    out = np.empty(len(a))
    counts = b - a + 1
    ends = np.cumsum(counts)
    lo = 0
    while lo < len(a):
        hi = int(np.searchsorted(ends, (ends[lo - 1] if lo else 0) + POINTS_PER_CALL, side="right"))
        hi = max(hi, lo + 1)
        out[lo:hi] = _pair_errors_block(level, a[lo:hi], b[lo:hi], before[lo:hi], after[lo:hi])
        lo = hi
    return out


def _windows(level: Level, a, b, before, after):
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


def _pair_errors_block(level: Level, a, b, before, after) -> np.ndarray:
    s = len(a)
    counts = b - a + 1
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    cand = np.repeat(np.arange(s), counts)
    key = np.arange(int(counts.sum())) - np.repeat(starts, counts) + np.repeat(a, counts)
    idx, offsets, slot_a = _windows(level, a, b, before, after)
    rot = level.rotation[idx]
    for k in range(1, 4):  # the reduced track is made sign-continuous between its kept keys
        at = offsets[:-1] + k
        at = at[at < offsets[1:]]
        flip = np.einsum("ij,ij->i", rot[at], rot[at - 1]) < 0
        rot[at[flip]] *= -1.0
    t0, t1 = level.times[a], level.times[b]
    tk = level.times[key]
    u = np.clip((tk - t0[cand]) / (t1 - t0)[cand], 0.0, 1.0)
    track = level.track_of[a]
    keys = Keys(times=level.times[idx], translation=level.translation[idx], rotation=rot,
                scale=level.scale[idx], euler=level.euler[idx], order=level.order[idx],
                offsets=offsets, tracks=tuple(level.tracks[j] for j in track))
    i0 = slot_a[cand]
    query = Query(i0=i0, i1=i0 + 1, u=u, first=offsets[:-1][cand], last=offsets[1:][cand] - 1, t=tk, track=cand)
    p = len(u)
    out_t, out_r, out_s = np.empty((p, 3)), np.empty((p, 4)), np.empty((p, 3))
    out_e = np.empty((p, 3)) if level.method.produces_euler else None
    with np.errstate(over="ignore", invalid="ignore"):
        level.method.evaluate(level.method.prepare(keys), query, out_t, out_r, out_s, out_e)
        err = level.errors(soa_from_trs(out_t, out_r, out_s), track[cand], level.grid_index[key])
    err = np.where(np.isfinite(err), err, np.inf)
    return np.maximum.reduceat(err, starts)


def search(level: Level, chunk: int = None) -> np.ndarray:
    """Keys to keep, (K,) bool: :func:`greedy` over chunks, then :func:`merge` across their seams."""
    chunk = CHUNK_KEYS if chunk is None else chunk
    # first each whole track as one segment: constant and linear tracks settle in one test, and a
    # method whose long segments fit better than its short ones (an eased curve) is not cut short
    first, last = level.offsets[:-1], level.offsets[1:] - 1
    open_ = np.flatnonzero(last - first > 1)
    whole = np.zeros(len(first), dtype=bool)
    if open_.size:
        whole[open_] = _pair_errors(level, first[open_], last[open_]) <= level.budget[open_]
    keep, seams = greedy(level, chunk, skip=whole)
    return merge(level, keep, stuck=~seams)


def _chunks(level: Level, chunk: int, skip):
    """Start and end key (global indices) of pieces of at most ``chunk`` intervals of each track not in ``skip``."""
    starts, ends = [], []
    for lo, hi, done in zip(level.offsets[:-1], level.offsets[1:], skip):
        if done:
            continue
        edges = np.unique(np.r_[np.arange(lo, hi - 1, chunk), hi - 1])
        starts.append(edges[:-1])
        ends.append(edges[1:])
    cat = lambda a: np.concatenate(a) if a else np.zeros(0, np.intp)  # noqa: E731
    return cat(starts).astype(np.intp), cat(ends).astype(np.intp)


_UP, _DOWN, _BISECT = 0, 1, 2


def greedy(level: Level, chunk: int, skip=None) -> tuple[np.ndarray, np.ndarray]:
    """Furthest-reaching segments: from each kept key, the furthest key the segment may end at.

    Every piece of at most ``chunk`` intervals (:func:`_chunks`) advances at
    once; each round tests one candidate end per piece, all pieces'
    candidates in one :func:`_pair_errors` call.  A segment's first
    candidate is as long as the piece's previous segment (smooth motion
    changes slowly); from there the reach gallops up (doubling steps) while
    tests pass, or down while they fail, then bisects between the furthest
    pass and the nearest failure.  Returns ``keep`` (K,) and ``seams`` (K,),
    the pieces' inner boundaries (kept by construction; :func:`merge`
    retests them).  Tracks marked in ``skip`` (tracks,) keep only their end keys.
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
    a = start.copy()                              # current segment start of each piece
    good = np.minimum(a + 1, stop)                # furthest end known to pass (an adjacent key always may)
    bad = np.full(len(a), -1)                     # nearest end known to fail
    step = np.ones(len(a), dtype=np.intp)         # gallop step
    phase = np.zeros(len(a), dtype=np.int8)
    budget = level.budget[level.track_of[start]] if len(start) else np.zeros(0)
    while True:
        active = np.flatnonzero(a < stop)
        if active.size == 0:
            return keep, seams
        g, b, st, ph = good[active], bad[active], step[active], phase[active]
        cand = np.where(ph == _UP, np.minimum(g + st, stop[active]),
                        np.where(ph == _DOWN, b - st, (g + b) // 2))
        ph = np.where((ph == _DOWN) & (cand <= g), _BISECT, ph)
        cand = np.where(ph == _BISECT, (g + b) // 2, cand)
        settle = ((ph == _UP) & (g >= stop[active])) | ((ph == _BISECT) & (b - g <= 1))
        test = ~settle
        if test.any():
            idx, c = active[test], cand[test]
            ok = _pair_errors(level, a[idx], c) <= budget[idx]
            was = phase[idx]
            good[idx[ok]] = c[ok]
            bad[idx[~ok]] = c[~ok]
            # up: passes double the step, a failure turns down (first test) or to bisection;
            # down: failures double the step, a pass turns to bisection
            first = (was == _UP) & (step[idx] > 1) & (good[idx] == a[idx] + 1)
            step[idx] = np.where(was == _BISECT, step[idx], np.where(ok == (was == _UP), 2 * step[idx],
                                                                    np.maximum(1, (c - a[idx]) // 8)))
            phase[idx] = np.where(was == _BISECT, _BISECT,
                                  np.where(was == _UP, np.where(ok, _UP, np.where(first, _DOWN, _BISECT)),
                                           np.where(ok, _BISECT, _DOWN)))
        done = active[settle]
        end = good[done]
        keep[end] = True
        length = end - a[done]
        a[done] = end
        good[done] = np.minimum(end + 1, stop[done])
        bad[done] = -1
        step[done] = np.maximum(length - 1, 1)   # the next first candidate: as long as this segment
        phase[done] = _UP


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
        ok = _pair_errors(level, a, b, before, after) <= level.budget[trk]
        keep[c[ok]] = False
        stuck[c[~ok]] = True
        stuck[a[ok]] = False  # their segments changed: test them again
        stuck[b[ok]] = False
    return keep


def _reduced_tracks(level: Level, keep) -> list:
    out = []
    for j, tr in enumerate(level.tracks):
        lo, hi = level.offsets[j], level.offsets[j + 1]
        idx = np.flatnonzero(keep[lo:hi])
        if idx.size == hi - lo:
            out.append(tr)
            continue
        euler = None if tr.euler is None else tr.euler[idx]
        out.append(tr.with_keys(tr.times[idx], tr.translation[idx], tr.rotation[idx], tr.scale[idx], euler=euler))
    return out


def _try_single_keys(level: Level, keep) -> None:
    """Tracks left with only their end keys keep just the first if holding it stays within budget."""
    counts = np.add.reduceat(keep.astype(np.intp), level.offsets[:-1]) if len(keep) else np.zeros(0, np.intp)
    sizes = np.diff(level.offsets)
    g = len(level.grid)
    for j in np.flatnonzero((counts == 2) & (sizes > 1)):
        lo = level.offsets[j]
        local = soa_from_trs(level.translation[lo:lo + 1], level.rotation[lo:lo + 1], level.scale[lo:lo + 1])
        err = level.errors(np.repeat(local, g, axis=1), np.full(g, j), np.arange(g))
        if np.all(err <= level.budget[j]):
            keep[lo + 1:level.offsets[j + 1]] = False


def repair(level: Level, keep, evaluate, method_name) -> list:
    """Re-evaluate the reduced level at every checked time and put keys back until within budget.

    Returns the reduced tracks; their world maps are written into ``level.world``.

    Raises
    ------
    KeybakeError
        Even every key of a track does not stay within its budget (the
        method differs from the reference evaluation by more than the
        tolerance).
    """
    _try_single_keys(level, keep)
    g = len(level.grid)
    grid_idx = np.arange(g)
    while True:
        tracks = _reduced_tracks(level, keep)
        t, r, s, _ = evaluate(tracks, level.grid, method=method_name)
        n = len(tracks)
        local = soa_from_trs(t.reshape(-1, 3), r.reshape(-1, 4), s.reshape(-1, 3))  # (12, n·G)
        track, at = np.repeat(np.arange(n), g), np.tile(grid_idx, n)
        world = level.world_of(local, track, at)
        err = level.errors(local, track, at, world=world).reshape(n, g)
        bad = ~(err <= level.budget[:, None])
        if not bad.any():
            level.world[:, (level.rows[:, None] * g + grid_idx).reshape(-1)] = world
            return tracks
        added = 0
        for j in np.flatnonzero(bad.any(axis=1)):
            lo, hi = level.offsets[j], level.offsets[j + 1]
            times = level.times[lo:hi]
            at = level.grid[bad[j]]
            i = np.clip(np.searchsorted(times, at, side="right") - 1, 0, hi - lo - 1)
            put = np.unique(np.concatenate([i, np.minimum(i + 1, hi - lo - 1)])) + lo
            if keep[put].all():  # a method reading further keys (a spline): the nearest dropped ones
                dropped = np.flatnonzero(~keep[lo:hi])
                left = np.searchsorted(dropped, i) - 1
                right = np.searchsorted(dropped, i + 1, side="right")
                put = np.concatenate([dropped[left[left >= 0]], dropped[right[right < len(dropped)]]]) + lo
            added += int((~keep[put]).sum())
            keep[put] = True
        if added == 0:
            j = int(np.flatnonzero(bad.any(axis=1))[0])
            worst = int(np.argmax(np.where(bad[j], err[j], -np.inf)))
            raise KeybakeError(
                f"expected the tolerance to be reachable, got an error of {err[j, worst]:.6g} with every key kept "
                f"(budget {level.budget[j]:.6g}): {{method}} {method_name} differs from the reference evaluation",
                track=level.tracks[j].label, time=float(level.grid[worst]), param="tolerance", mentions=("method",))
