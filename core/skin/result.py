"""A skinning bake that computes its points block by block, when they are written.

:class:`SkinBake` holds, per baked prim, a :class:`SkinPrim`: how to skin
any run of samples (a slice of ``times``).  The writers ask for blocks of
samples (:meth:`SkinBake.blocks`), each block holding about ``block``
(sample, vertex) pairs (at least one sample), so the output points of a prim
are never all in memory at once.  ``bake.points[path]`` (and
``bake.normals[path]``) still give the whole (S, V, 3) array, computed on
demand, for library use.

Pure numpy: no OpenUSD import (the glTF bake uses it too).
"""
from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from ..errors import KeybakeError
from ..model import Animation
from ..resample import resample
from .blend import DEFAULT_BLOCK

__all__ = ["SkinBake", "SkinPrim", "SPACES", "sample_times", "Windowed", "MATRIX_WINDOW"]

#: Samples of joint matrices computed at once: a block of points may be one
#: sample, and composing J joints is a Python loop over joints (vectorised
#: over samples), so matrices are made for this many samples at a time and
#: sliced (memory: MATRIX_WINDOW × J × 128 bytes).
MATRIX_WINDOW = 256

#: Spaces of the baked points: ``prim`` (each prim's own space, what a USD
#: overlay needs), ``world``, ``skel`` (the skeleton's space; docs/skinning.md).
SPACES = ("prim", "world", "skel")


@dataclass(frozen=True, eq=False)
class SkinPrim:
    """One skinned prim (or glTF mesh primitive) of a bake.

    path : its name in the bake (USD prim path; glTF: the mesh node's path,
    ``/Figure/primitive1`` for primitives after the first); vertices : V;
    points(samples) -> (len, V, 3) for a slice of sample indices;
    normals(samples) -> (len, N, 3) or None when it has no skinned normals;
    faces : (F, 3) triangles when the bake carries them (glTF), else None
    (the writer reads the USD prim's own); skinning : "lbs" or "dqs".
    """

    path: str
    vertices: int
    points: Callable
    normals: Callable | None = None
    faces: np.ndarray | None = None
    skinning: str = "lbs"


class _Whole(Mapping):
    """``path -> (S, V, 3)`` computed on demand from a bake's prims (``points`` or ``normals``)."""

    def __init__(self, bake: "SkinBake", which: str):
        self._bake, self._which = bake, which

    def _has(self, prim: SkinPrim) -> bool:
        return self._which == "points" or prim.normals is not None

    def __getitem__(self, path):
        prim = self._bake.prims[path]
        if not self._has(prim):
            raise KeyError(path)
        return np.concatenate([b for _, b in self._bake.blocks(path, self._which)], axis=0)

    def __iter__(self):
        return (p for p, prim in self._bake.prims.items() if self._has(prim))

    def __len__(self):
        return sum(1 for _ in self)


@dataclass
class SkinBake:
    """Baked skinning: ``times`` (S,) and, per skinned prim, its :class:`SkinPrim` in ``prims``.

    ``points`` / ``normals``: mappings path -> (S, V, 3) / (S, N, 3) in
    ``space`` (see :data:`SPACES`), computed when read; ``transforms``:
    per rigidly skinned prim that is not point-based, its new local
    transform (S, 4, 4), column-vector; ``skinning``: path -> "lbs"/"dqs";
    ``roots``: the SkelRoot paths whose skinning an overlay switches off;
    ``animation`` carries the source's timing, metadata and path; ``block``:
    (sample, vertex) pairs per block; ``progress(done, total)`` is called as
    point blocks are computed.
    """

    animation: Animation
    times: np.ndarray
    space: str = "prim"
    prims: dict = field(default_factory=dict)
    transforms: dict = field(default_factory=dict)
    skinning: dict = field(default_factory=dict)
    roots: list = field(default_factory=list)
    block: int = DEFAULT_BLOCK
    progress: Callable | None = None
    _done: int = 0

    @property
    def points(self) -> Mapping:
        return _Whole(self, "points")

    @property
    def normals(self) -> Mapping:
        return _Whole(self, "normals")

    def add(self, prim: SkinPrim) -> None:
        self.prims[prim.path] = prim
        self.skinning[prim.path] = prim.skinning

    def sample_slices(self, vertices: int):
        """Slices of sample indices with about ``block`` (sample, vertex) pairs each (at least one sample)."""
        if self.block < 1:
            raise KeybakeError(f"block: expected a positive number of (sample, vertex) pairs, got {self.block}",
                               param="block")
        per = max(1, self.block // max(1, vertices))
        return [slice(s, min(len(self.times), s + per)) for s in range(0, len(self.times), per)]

    def blocks(self, path: str, which: str = "points", slices=None):
        """``(slice, array)`` pairs covering every sample of ``path``'s points (or normals)."""
        prim = self.prims[path]
        compute = prim.points if which == "points" else prim.normals
        for ss in slices if slices is not None else self.sample_slices(prim.vertices):
            block = compute(ss)
            if which == "points":
                self._tick((ss.stop - ss.start) * prim.vertices)
            yield ss, block

    def total(self) -> int:
        """(sample, point) pairs of the whole bake, for progress."""
        return len(self.times) * sum(p.vertices for p in self.prims.values())

    def _tick(self, pairs: int) -> None:
        self._done = min(self.total(), self._done + pairs)
        if self.progress is not None:
            self.progress(self._done, self.total())


class Windowed:
    """``compute(slice) -> array`` evaluated for windows of at least ``window`` samples and sliced.

    Blocks are asked for in increasing order (each writer pass walks the
    samples once), so one window is kept.
    """

    def __init__(self, compute: Callable, total: int, window: int = MATRIX_WINDOW):
        self.compute, self.total, self.window = compute, total, window
        self._span, self._value = slice(0, 0), None

    def __call__(self, ss: slice) -> np.ndarray:
        if not (self._span.start <= ss.start and ss.stop <= self._span.stop):
            span = slice(ss.start, min(self.total, max(ss.stop, ss.start + self.window)))
            self._span, self._value = span, self.compute(span)
        return self._value[ss.start - self._span.start: ss.stop - self._span.start]


def sample_times(animation: Animation, method: str, options: dict) -> tuple[np.ndarray, dict]:
    """The sample times (resample's own rules and checks) and the tracks baked at them, by name.

    ``method="source"``: the times only (any method gives the same times;
    the source's own evaluation is the caller's).  An animation without
    tracks gives one sample at its start.
    """
    tracks = animation.tracks
    if not tracks:
        t0 = animation.start_time_code if animation.start_time_code is not None else 0.0
        return np.array([float(t0)]), {}
    stand_in = method == "source"
    baked = resample(animation, method="slerp" if stand_in else method, **options)
    times = np.asarray(baked.tracks[0].times)
    return times, ({} if stand_in else {(t.name, t.joint): t for t in baked.tracks})
