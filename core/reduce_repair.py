"""The verification behind :func:`keybake.reduce`: the reduced level measured with the real method.

:func:`repair` re-evaluates the whole reduced level with the real method at
every checked time (key times and midpoints), then only the tracks it
changed, and mends any time beyond its budget — a fitted key gets its input
value back, else original keys around the time are put back — until none
is: the bound is measured, not assumed.
"""
from __future__ import annotations

import numpy as np

from .errors import KeybakeError
from .hierarchy import soa_from_trs
from .reduce_level import Level, rows_index
from .reduce_search import POINTS_PER_CALL

__all__ = ["repair"]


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
