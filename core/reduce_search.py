"""The key search behind :func:`keybake.reduce`: one level of a hierarchy at a time.

All tracks of one level (same depth) are reduced together, vectorised over
tracks and candidate keys.  A candidate segment is tested by evaluating the
method on a small track of its two end keys (plus the keys around them) at
the original key times between them, all candidates of a round in one call
(:func:`_pair_errors`).  :func:`search` first tries each whole track as one
segment, then walks the others greedily (:func:`greedy`: from each kept key
a reach close to the furthest one, pieces of :data:`CHUNK_KEYS` keys side by
side, each next candidate predicted from the errors measured so far), then
drops any kept key that can still go (:func:`merge`).  :func:`repair`
re-evaluates the whole reduced level with the real method at every checked
time (key times and midpoints), then only the tracks it changed, and puts
back original keys around any time beyond its budget, until none is: the
bound is measured, not assumed.

The error measure is :meth:`keybake.reduce_level.Level.errors`.
"""
from __future__ import annotations

import numpy as np

from .errors import KeybakeError
from .hierarchy import soa_from_trs
from .methods import Keys, Query
from .reduce_level import Level, rows_index

__all__ = ["search", "greedy", "merge", "repair", "track_errors", "POINTS_PER_CALL", "CHUNK_KEYS", "ACCEPT"]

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


def _reduced_tracks(level: Level, keep, which=None) -> list:
    """The tracks (those in ``which``, default all) with only their kept keys (fitted values where fitted)."""
    out = []
    k = level.keys
    for j in range(len(level.tracks)) if which is None else which:
        tr = level.tracks[j]
        lo, hi = level.offsets[j], level.offsets[j + 1]
        idx = np.flatnonzero(keep[lo:hi])
        if level.fitted is not None and level.fitted[j]:
            at = idx + lo
            out.append(tr.with_keys(tr.times[idx], k.translation[at], k.rotation[at], k.scale[at]))
            continue
        if idx.size == hi - lo:
            out.append(tr)
            continue
        euler = None if tr.euler is None else tr.euler[idx]
        out.append(tr.with_keys(tr.times[idx], tr.translation[idx], tr.rotation[idx], tr.scale[idx], euler=euler))
    return out


def _blocks(tracks, g):
    """Slices of ``tracks`` (an index array) holding about :data:`POINTS_PER_CALL` · 4 checked samples each."""
    per = max(1, (4 * POINTS_PER_CALL) // max(g, 1))
    return [tracks[i:i + per] for i in range(0, len(tracks), per)]


def _try_single_keys(level: Level, keep) -> None:
    """Tracks left with only their end keys keep just the first if holding it stays within budget."""
    counts = np.add.reduceat(keep.astype(np.intp), level.offsets[:-1]) if len(keep) else np.zeros(0, np.intp)
    g = len(level.grid)
    k = level.keys
    for js in _blocks(np.flatnonzero((counts == 2) & (np.diff(level.offsets) > 1)), g):
        lo = level.offsets[js]
        local = np.repeat(soa_from_trs(k.translation[lo], k.rotation[lo], k.scale[lo]), g, axis=1)
        err = level.row_errors(local, js)[1].reshape(len(js), g)
        hold = np.all(err <= level.budget[js, None], axis=1)
        drop = np.zeros(len(keep) + 1, np.intp)  # every key after the first of a held track
        np.add.at(drop, lo[hold] + 1, 1)
        np.add.at(drop, level.offsets[js[hold] + 1], -1)
        keep &= np.cumsum(drop[:-1]) == 0


def _measure(level: Level, keep, which, evaluate, method_name, err, shell) -> None:
    """Evaluate tracks ``which`` reduced, with the real method at every checked time: their world maps
    go into ``level.world``, their budget measure (G,) into the rows of ``err`` and their shell error into ``shell``."""
    g = len(level.grid)
    world3 = level.world.reshape(12, -1, g)
    for js in _blocks(which, g):
        t, r, s, _ = evaluate(_reduced_tracks(level, keep, js), level.grid, method=method_name)
        local = soa_from_trs(t.reshape(-1, 3), r.reshape(-1, 4), s.reshape(-1, 3))  # (12, len(js)·G)
        world, e, v = level.row_errors(local, js)
        err[js], shell[js] = e.reshape(len(js), g), v.reshape(len(js), g)
        world3[:, rows_index(level.rows[js])] = world.reshape(12, len(js), g)


def _put_back(level: Level, keep, bad) -> np.ndarray:
    """Mend every (track, checked time) in ``bad`` (tracks, G); returns the tracks changed.

    Where a key bracketing the time carries a fitted value, it gets its input
    value back first (:func:`_restore_inputs`); elsewhere the original keys
    around the time are kept: the keys bracketing it, or, when both are kept
    already (a method reading further keys, a spline), the nearest dropped
    key on each side.
    """
    g = len(level.grid)
    j, at = np.nonzero(bad)
    code = level.track_of * g + level.grid_index  # increasing: tracks in order, keys in time order
    lo, hi = level.offsets[j], level.offsets[j + 1] - 1
    i = np.clip(np.searchsorted(code, j * g + at, side="right") - 1, lo, hi)
    nxt = np.minimum(i + 1, hi)
    # the kept keys around each time: a fitted one among them is restored instead of adding keys
    kept = np.flatnonzero(keep)
    ka = kept[np.clip(np.searchsorted(kept, i, side="right") - 1, 0, len(kept) - 1)]
    kb = kept[np.clip(np.searchsorted(kept, nxt), 0, len(kept) - 1)]
    restored = _restore_inputs(level, np.concatenate([ka, kb]))
    mend = ~np.isin(j, restored)
    j, i, nxt = j[mend], i[mend], nxt[mend]
    both = keep[i] & keep[nxt]
    dropped = np.flatnonzero(~keep)
    left = np.searchsorted(dropped, i[both]) - 1
    right = np.searchsorted(dropped, nxt[both], side="right")
    jb = j[both]
    left_ok = left >= 0
    left_ok[left_ok] = level.track_of[dropped[left[left_ok]]] == jb[left_ok]
    right_ok = right < len(dropped)
    right_ok[right_ok] = level.track_of[dropped[right[right_ok]]] == jb[right_ok]
    put = np.concatenate([i[~both], nxt[~both], dropped[left[left_ok]], dropped[right[right_ok]]])
    put = put[~keep[put]]
    keep[put] = True
    return np.union1d(level.track_of[put], restored)


def _restore_inputs(level: Level, at) -> np.ndarray:
    """Give the keys ``at`` their input values back where they were fitted; returns the tracks changed."""
    if level.input_keys is None:
        return np.zeros(0, np.intp)
    k, src = level.keys, level.input_keys
    at = np.unique(at)
    moved = at[np.any(k.translation[at] != src.translation[at], axis=1) | np.any(k.rotation[at] != src.rotation[at], axis=1)
               | np.any(k.scale[at] != src.scale[at], axis=1)]
    for name in ("translation", "rotation", "scale"):
        getattr(k, name)[moved] = getattr(src, name)[moved]
    return np.unique(level.track_of[moved])


def repair(level: Level, keep, evaluate, method_name) -> tuple[list, np.ndarray]:
    """Re-evaluate the reduced level at every checked time and put keys back until within budget.

    Only the tracks whose keys changed are evaluated again.  Returns the
    reduced tracks and their shell errors (tracks, G), the displacement of
    their own virtual vertices; their world maps are written into ``level.world``.

    Raises
    ------
    KeybakeError
        Even every key of a track does not stay within its budget (the
        method differs from the reference evaluation by more than the
        tolerance).
    """
    _try_single_keys(level, keep)
    n, g = len(level.tracks), len(level.grid)
    err, shell = np.empty((n, g)), np.empty((n, g))
    changed = np.arange(n)
    while True:
        _measure(level, keep, changed, evaluate, method_name, err, shell)
        bad = ~(err <= level.budget[:, None])
        if not bad.any():
            return _reduced_tracks(level, keep), shell
        changed = _put_back(level, keep, bad)
        if changed.size == 0:
            j = int(np.flatnonzero(bad.any(axis=1))[0])
            worst = int(np.argmax(np.where(bad[j], err[j], -np.inf)))
            raise KeybakeError(
                f"expected the tolerance to be reachable, got an error of {err[j, worst]:.6g} with every key kept "
                f"(budget {level.budget[j]:.6g}): {{method}} {method_name} differs from the reference evaluation",
                track=level.tracks[j].label, time=float(level.grid[worst]), param="tolerance", mentions=("method",))
