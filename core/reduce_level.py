"""The tracks of one hierarchy level, concatenated, and their error measure (for :mod:`keybake.reduce_search`).

The keys are a :class:`keybake.methods.Keys` (the same concatenation every
method reads), so a candidate segment is a gather of those arrays.  An
error is the world-space displacement of the track's virtual vertices
(:func:`~keybake.hierarchy.soa_shell_error`), with the parent's *reduced*
world map; a track with children must also keep its budget at its
descendants' vertices, bounded by ``|Δ o| + R·stretch·‖ΔA‖_F`` for a
descendant's origin ``o`` (in the track's frame, carried by the input's
motion), so its children stay reducible.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .hierarchy import soa_compose, soa_shell_error
from .methods import Keys, build_keys

__all__ = ["Level", "rows_index"]


@dataclass
class Level:
    """The keys of the tracks of one level (``keys``: K keys, ``keys.offsets`` per track) and their context.

    ``rows`` are the tracks' rows in the group arrays ``ref`` (reference
    world maps) and ``world`` (reduced world maps, filled level by level),
    both (12, n·G) component-major (:func:`~keybake.hierarchy.soa_from_trs`;
    track row r at grid index g is column r·G + g); ``below`` (level tracks, G, k, 3) descendants' origins in each
    track's frame with ``stretch`` (level tracks, G, k) and ``inner`` (level
    tracks,) marking the tracks that have any (padded by repeating the first);
    ``parent_rows`` the parent's row or -1.  ``grid_index`` (K,) is
    each key's index in the checked times ``grid`` (G,); ``track_of`` (K,) its track.
    """

    keys: Keys
    rows: np.ndarray
    parent_rows: np.ndarray
    budget: np.ndarray
    track_of: np.ndarray
    grid_index: np.ndarray
    grid: np.ndarray
    ref: np.ndarray
    world: np.ndarray
    below: np.ndarray
    stretch: np.ndarray
    inner: np.ndarray
    shell: float
    method: object
    offset: np.ndarray = None
    has_offset: np.ndarray = None
    #: (tracks,) bool: tracks whose kept keys carry fitted values (:mod:`keybake.reduce_fit`), not the input's
    fitted: np.ndarray = None
    #: the input's keys when ``keys`` holds fitted values (repair restores them where the bound fails)
    input_keys: Keys = None

    # the key arrays, as the search reads them
    tracks = property(lambda self: self.keys.tracks)
    offsets = property(lambda self: self.keys.offsets)
    times = property(lambda self: self.keys.times)

    @classmethod
    def build(cls, tracks, rows, parent_rows, budget, grid, ref, world, below, shell, method,
              offsets=None) -> "Level":
        keys = build_keys(tracks, euler=method.needs_euler)
        counts = np.diff(keys.offsets)
        return cls(keys, np.asarray(rows), np.asarray(parent_rows), np.asarray(budget, dtype=np.float64),
                   np.repeat(np.arange(len(counts)), counts), np.searchsorted(grid, keys.times), grid,
                   ref, world, *_pad(below, len(grid)), shell, method, *_offsets_soa(offsets, len(counts), len(grid)))

    def world_of(self, local, track, g) -> np.ndarray:
        """World maps (12, P) of tracks ``track`` (P,) at grid indices ``g`` (P,) with local maps ``local`` (12, P).

        A track's ``offset`` (the USD prims between it and its parent track) applies before its parent.
        """
        if self.offset is not None:
            moved = self.has_offset[track]
            if moved.any():
                local = local.copy()
                local[:, moved] = soa_compose(self.offset[:, track[moved] * len(self.grid) + g[moved]], local[:, moved])
        prow = self.parent_rows[track]
        has_parent = prow >= 0
        if not has_parent.any():
            return local
        world = local.copy()
        idx = prow[has_parent] * len(self.grid) + g[has_parent]
        world[:, has_parent] = soa_compose(self.world[:, idx], local[:, has_parent])
        return world

    def errors(self, local, track, g, world=None) -> np.ndarray:
        """Budget measure (P,) of tracks ``track`` (P,) at grid indices ``g`` (P,) with local maps ``local`` (12, P).

        ``world``: the world maps of ``local`` when the caller has them already.
        """
        delta = self.world_of(local, track, g) if world is None else world
        delta = delta - self.ref[:, self.rows[track] * len(self.grid) + g]
        return self._budget_measure(delta, soa_shell_error(delta, self.shell), track, g)

    def row_errors(self, local, js) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """World maps (12, m·G), budget measure and shell error (m·G,) of whole tracks ``js`` (m,) at every
        checked time, from their local maps ``local`` (12, m·G) (track-major: ``js[i]`` at grid index g is
        column i·G + g).  Each track's columns are one contiguous run in the group arrays, so they are
        taken as blocks (one slice when the rows are consecutive), not gathered one sample at a time."""
        g = len(self.grid)
        m = len(js)
        if self.offset is not None and self.has_offset[js].any():
            moved = np.flatnonzero(self.has_offset[js])
            cols = (moved[:, None] * g + np.arange(g)).reshape(-1)
            src = (js[moved][:, None] * g + np.arange(g)).reshape(-1)
            local = local.copy()
            local[:, cols] = soa_compose(self.offset[:, src], local[:, cols])
        world = local
        prow = self.parent_rows[js]
        if (prow >= 0).any():
            world = local.copy()
            has = np.flatnonzero(prow >= 0)
            cols = (has[:, None] * g + np.arange(g)).reshape(-1)
            parent = self.world.reshape(12, -1, g)[:, rows_index(prow[has])].reshape(12, -1)
            world[:, cols] = soa_compose(parent, local[:, cols])
        delta = world - self.ref.reshape(12, -1, g)[:, rows_index(self.rows[js])].reshape(12, m * g)
        shell = soa_shell_error(delta, self.shell)
        if not self.inner[js].any():
            return world, shell, shell
        return world, self._budget_measure(delta, shell, np.repeat(js, g), np.tile(np.arange(g), m)), shell

    def _budget_measure(self, delta, err, track, g) -> np.ndarray:
        """The shell error ``err`` (P,), raised where a track has descendants to their vertices' bound."""
        inner = self.inner[track]
        if not inner.any():
            return err
        err = err.copy()
        d = delta[:, inner]
        pts = self.below[track[inner], g[inner]]  # (p, k, 3)
        x, y, z = pts[..., 0], pts[..., 1], pts[..., 2]
        sq = 0.0
        for i in range(3):
            row = d[4 * i, :, None] * x + d[4 * i + 1, :, None] * y + d[4 * i + 2, :, None] * z + d[4 * i + 3, :, None]
            sq = sq + row * row
        lin = np.sqrt(sum(d[4 * i + j] ** 2 for i in range(3) for j in range(3)))
        bound = np.sqrt(sq) + self.shell * self.stretch[track[inner], g[inner]] * lin[:, None]
        err[inner] = np.maximum(err[inner], bound.max(axis=1))
        return err


def rows_index(rows):
    """``rows`` (m,) as an index of the track axis: a slice (a view, no copy) when they are consecutive."""
    if len(rows) and rows[-1] - rows[0] == len(rows) - 1 and np.all(np.diff(rows) == 1):
        return slice(int(rows[0]), int(rows[-1]) + 1)
    return rows


def _offsets_soa(offsets, n, g):
    """Per-track (G, 3, 4) offsets (or None) as one (12, n·G) array and a mask, or (None, None) if there are none."""
    if not offsets or all(o is None for o in offsets):
        return None, None
    out = np.empty((12, n * g))
    has = np.array([o is not None for o in offsets], dtype=bool)
    for j, o in enumerate(offsets):
        if o is not None:
            out[:, j * g:(j + 1) * g] = o.reshape(g, 12).T
    return out, has


def _pad(below, g):
    """Stack per-track (G, k, 3) descendant origins into (tracks, G, kmax, 3), repeating each track's first point."""
    k = max((b[0].shape[1] for b in below if b is not None), default=1)
    pts = np.zeros((len(below), g, k, 3))
    st = np.zeros((len(below), g, k))
    inner = np.array([b is not None for b in below], dtype=bool)
    for j, b in enumerate(below):
        if b is not None:
            x, s = b
            pts[j, :, :x.shape[1]], st[j, :, :x.shape[1]] = x, s
            pts[j, :, x.shape[1]:], st[j, :, x.shape[1]:] = x[:, :1], s[:, :1]
    return pts, st, inner
