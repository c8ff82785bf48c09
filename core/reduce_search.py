"""The key search behind :func:`keybake.reduce`: one level of a hierarchy at a time.

All tracks of one level (same depth) are reduced together, vectorised over
tracks and candidate keys.  The search is a bottom-up merge: every round
tries to drop every other kept key of every track (the keys whose rank in
their track's kept list has the round's parity), each test evaluating the
method between the dropped key's two kept neighbours — a two-key track per
candidate, all candidates in one call — at every original key time between
them.  A key that fails is "stuck" until one of its neighbours is dropped
(its test would give the same answer); the search ends when every interior
kept key is stuck.  Then :func:`repair` re-evaluates the whole reduced level
with the real method at every checked time (key times and midpoints) and
puts back the original keys around any time that exceeds its budget, until
none does: the bound is measured, not assumed.

An error is the world-space displacement of the track's virtual vertices
(:func:`~keybake.hierarchy.shell_error`), with the parent's *reduced* world
map; a track with children must also keep the bound
:func:`~keybake.hierarchy.ball_error` on the ball (radius ``rho``) that holds
all its descendants' vertices, so its children stay reducible.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import KeybakeError
from .hierarchy import affine_from_trs, ball_error, compose, shell_error
from .methods import Keys, Query
from .model import track_euler
from .quaternion import quat_make_continuous

__all__ = ["Level", "search", "repair", "POINTS_PER_CALL"]

#: Candidate points evaluated per method call, bounding temporaries (~200 B each).
POINTS_PER_CALL = 1 << 18


@dataclass
class Level:
    """The keys of the tracks of one level, concatenated (K keys), and their context.

    ``rows`` are the tracks' rows in the group arrays ``ref`` (reference
    world maps, (n, G, 3, 4)), ``world`` (reduced world maps, filled level by
    level) and ``rho`` ((n, G) radius of the descendants' ball, 0 for a
    leaf); ``parent_rows`` the parent's row or -1.  ``grid_index`` (K,) is
    each key's index in the checked times ``grid`` (G,).
    """

    tracks: tuple
    rows: np.ndarray
    parent_rows: np.ndarray
    budget: np.ndarray
    offsets: np.ndarray
    times: np.ndarray
    translation: np.ndarray
    rotation: np.ndarray
    scale: np.ndarray
    euler: np.ndarray
    order: np.ndarray
    track_of: np.ndarray
    grid_index: np.ndarray
    grid: np.ndarray
    ref: np.ndarray
    world: np.ndarray
    rho: np.ndarray
    shell: float
    method: object

    @classmethod
    def build(cls, tracks, rows, parent_rows, budget, grid, ref, world, rho, shell, method) -> "Level":
        counts = [t.key_count for t in tracks]
        cat = lambda arrays: np.concatenate(arrays)  # noqa: E731
        eulers = [track_euler(t) for t in tracks] if method.needs_euler else [(np.zeros((c, 3)), "XYZ") for c in counts]
        times = cat([t.times for t in tracks])
        return cls(tuple(tracks), np.asarray(rows), np.asarray(parent_rows), np.asarray(budget, dtype=np.float64),
                   np.concatenate([[0], np.cumsum(counts)]).astype(np.intp), times,
                   cat([t.translation for t in tracks]), cat([quat_make_continuous(t.rotation) for t in tracks]),
                   cat([t.scale for t in tracks]), cat([e for e, _ in eulers]),
                   np.repeat(np.array([o for _, o in eulers], dtype=object), counts),
                   np.repeat(np.arange(len(tracks)), counts), np.searchsorted(grid, times), grid,
                   ref, world, rho, shell, method)

    def errors(self, local, track, g) -> np.ndarray:
        """Budget measure at grid indices ``g`` (P,) of tracks ``track`` (P,) whose local maps are ``local`` (P, 3, 4)."""
        prow = self.parent_rows[track]
        world = local
        has_parent = prow >= 0
        if has_parent.any():
            world = local.copy()
            world[has_parent] = compose(self.world[prow[has_parent], g[has_parent]], local[has_parent])
        rows = self.rows[track]
        delta = world - self.ref[rows, g]
        err = shell_error(delta, self.shell)
        rho = self.rho[rows, g]
        inner = rho > 0
        if inner.any():
            err[inner] = np.maximum(err[inner], ball_error(delta[inner], rho[inner]))
        return err


def _pair_errors(level: Level, a, b) -> np.ndarray:
    """Largest error of each two-key segment a[i] -> b[i] (global key indices) at the key times between them."""
    out = np.empty(len(a))
    counts = b - a + 1
    ends = np.cumsum(counts)
    lo = 0
    while lo < len(a):
        hi = int(np.searchsorted(ends, (ends[lo - 1] if lo else 0) + POINTS_PER_CALL, side="right"))
        hi = max(hi, lo + 1)
        out[lo:hi] = _pair_errors_block(level, a[lo:hi], b[lo:hi])
        lo = hi
    return out


def _pair_errors_block(level: Level, a, b) -> np.ndarray:
    s = len(a)
    counts = b - a + 1
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    cand = np.repeat(np.arange(s), counts)
    key = np.arange(int(counts.sum())) - np.repeat(starts, counts) + np.repeat(a, counts)
    ab = np.stack([a, b], axis=1).reshape(-1)
    rot = level.rotation[ab].reshape(s, 2, 4).copy()
    flip = np.einsum("ij,ij->i", rot[:, 0], rot[:, 1]) < 0
    rot[flip, 1] *= -1.0  # the reduced track is made sign-continuous between its kept keys
    t0, t1 = level.times[a], level.times[b]
    tk = level.times[key]
    u = np.clip((tk - t0[cand]) / (t1 - t0)[cand], 0.0, 1.0)
    track = level.track_of[a]
    keys = Keys(times=level.times[ab], translation=level.translation[ab], rotation=rot.reshape(-1, 4),
                scale=level.scale[ab], euler=level.euler[ab], order=level.order[ab],
                offsets=np.arange(0, 2 * s + 1, 2, dtype=np.intp), tracks=tuple(level.tracks[j] for j in track))
    i0 = 2 * cand
    query = Query(i0=i0, i1=i0 + 1, u=u, first=i0, last=i0 + 1, t=tk, track=cand)
    p = len(u)
    out_t, out_r, out_s = np.empty((p, 3)), np.empty((p, 4)), np.empty((p, 3))
    out_e = np.empty((p, 3)) if level.method.produces_euler else None
    with np.errstate(over="ignore", invalid="ignore"):
        level.method.evaluate(level.method.prepare(keys), query, out_t, out_r, out_s, out_e)
        err = level.errors(affine_from_trs(out_t, out_r, out_s), track[cand], level.grid_index[key])
    err = np.where(np.isfinite(err), err, np.inf)
    return np.maximum.reduceat(err, starts)


def search(level: Level) -> np.ndarray:
    """Keys to keep, (K,) bool: bottom-up merging until every interior kept key is stuck."""
    k = len(level.times)
    keep = np.ones(k, dtype=bool)
    stuck = np.zeros(k, dtype=bool)
    ends = np.zeros(k, dtype=bool)
    ends[level.offsets[:-1]] = True
    ends[level.offsets[1:] - 1] = True
    parity = 0
    while True:
        kept = np.flatnonzero(keep)
        movable = ~ends[kept] & ~stuck[kept]
        if not movable.any():
            return keep
        first = np.searchsorted(kept, level.offsets[:-1])  # rank 0 of each track in ``kept``
        rank = np.arange(len(kept)) - first[level.track_of[kept]]
        ci = np.flatnonzero(movable & (rank % 2 == parity))
        parity ^= 1
        if ci.size == 0:
            continue
        a, c, b = kept[ci - 1], kept[ci], kept[ci + 1]
        ok = _pair_errors(level, a, b) <= level.budget[level.track_of[c]]
        keep[c[ok]] = False
        stuck[c[~ok]] = True
        stuck[a[ok]] = False  # their segments changed: test them again
        stuck[b[ok]] = False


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
        local = affine_from_trs(level.translation[lo], level.rotation[lo], level.scale[lo])
        err = level.errors(np.broadcast_to(local, (g, 3, 4)).copy(), np.full(g, j), np.arange(g))
        if np.all(err <= level.budget[j]):
            keep[lo + 1:level.offsets[j + 1]] = False


def repair(level: Level, keep, evaluate, method_name) -> tuple[list, np.ndarray]:
    """Re-evaluate the reduced level at every checked time and put keys back until within budget.

    Returns the reduced tracks and their world maps (tracks, G, 3, 4);
    ``level.world`` rows are filled in.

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
        local = affine_from_trs(t, r, s)  # (n, G, 3, 4)
        n = len(tracks)
        err = level.errors(local.reshape(n * g, 3, 4), np.repeat(np.arange(n), g), np.tile(grid_idx, n)).reshape(n, g)
        bad = ~(err <= level.budget[:, None])
        world = local.copy()
        for j in np.flatnonzero(level.parent_rows >= 0):
            world[j] = compose(level.world[level.parent_rows[j]], local[j])
        if not bad.any():
            level.world[level.rows] = world
            return tracks, world
        added = 0
        for j in np.flatnonzero(bad.any(axis=1)):
            lo, hi = level.offsets[j], level.offsets[j + 1]
            times = level.times[lo:hi]
            at = level.grid[bad[j]]
            i = np.clip(np.searchsorted(times, at, side="right") - 1, 0, hi - lo - 1)
            put = np.unique(np.concatenate([i, np.minimum(i + 1, hi - lo - 1)])) + lo
            added += int((~keep[put]).sum())
            keep[put] = True
        if added == 0:
            j = int(np.flatnonzero(bad.any(axis=1))[0])
            worst = int(np.argmax(np.where(bad[j], err[j], -np.inf)))
            raise KeybakeError(
                f"expected the tolerance to be reachable, got an error of {err[j, worst]:.6g} with every key kept "
                f"(budget {level.budget[j]:.6g}): --method {method_name} differs from the reference evaluation",
                track=level.tracks[j].label, time=float(level.grid[worst]), param="tolerance")
