"""``reduce``: the fewest keys that stay within a world-space error bound (issue 12).

The measure is ACL's virtual-vertex error: the six points ±R along each
local axis of a track (R the *shell* radius), carried by the track's world
map (its parent's world map times its local map); the error at a time is the
largest displacement of those points between the input and the result, both
evaluated with the same method.  In ``space="world"`` (the default) a
child's error includes every ancestor's reduction: parents are reduced
first, each child is then reduced against its *reduced* parents.  So that a
child stays reducible, a track with descendants must also stay within D at
its descendants' vertices (carried by their input motion): even keeping all
its keys, a child is then within D.

Checked times: every key time of every track of the same hierarchy plus the
midpoint between consecutive ones.  The search tests the original key times
of each track; the whole result is then re-evaluated at every checked time
and keys are put back wherever the bound is exceeded, before the next level.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .compare import check_tolerances
from .errors import KeybakeError, expect_choice
from .hierarchy import forest, soa_compose, soa_from_affine, soa_from_trs, soa_shell_error
from .methods import get_method
from .model import Animation
from .reduce_fit import refine
from .reduce_level import Level
from .reduce_repair import repair
from .reduce_search import merge, search, track_errors
from .resample import evaluate

__all__ = ["reduce", "reduce_with_report", "measure_errors", "Reduction", "TrackReduction", "REDUCE_DEFAULTS",
           "default_shell", "default_tolerance", "SPACES"]

#: Defaults in metres (converted with the stage's metersPerUnit, default 0.01 m per unit).
REDUCE_DEFAULTS = dict(tolerance_m=1e-4, shell_m=0.03, meters_per_unit=0.01, method="slerp", space="world")
SPACES = ("world", "local")
#: Samples (tracks × checked times) held per group of hierarchies; bounds memory (~300 B each).
GROUP_SAMPLES = 1 << 21
#: Samples (tracks × checked times) evaluated per call while building the reference.
EVALUATE_SAMPLES = 1 << 17


def _meters_per_unit(animation: Animation) -> float:
    mpu = animation.metadata.get("metersPerUnit")
    try:
        mpu = float(mpu)
    except (TypeError, ValueError):
        return REDUCE_DEFAULTS["meters_per_unit"]
    return mpu if math.isfinite(mpu) and mpu > 0 else REDUCE_DEFAULTS["meters_per_unit"]


def default_shell(animation: Animation) -> float:
    """3 cm in scene units: 0.03 / metersPerUnit (3 units for centimetre scenes, the default)."""
    return REDUCE_DEFAULTS["shell_m"] / _meters_per_unit(animation)


def default_tolerance(animation: Animation) -> float:
    """0.1 mm in scene units: 1e-4 / metersPerUnit (0.01 units for centimetre scenes)."""
    return REDUCE_DEFAULTS["tolerance_m"] / _meters_per_unit(animation)


@dataclass(frozen=True)
class TrackReduction:
    """Figures for one track: keys in and out, the budget it was held to, and the measured error.

    ``max_error`` is the largest shell-vertex displacement over the checked
    times (scene units), at ``worst_time``.
    """

    label: str
    keys_in: int
    keys_out: int
    budget: float
    max_error: float
    worst_time: float | None

    def as_dict(self) -> dict:
        return {"label": self.label, "keysIn": self.keys_in, "keysOut": self.keys_out, "budget": self.budget,
                "maxError": self.max_error, "worstTime": self.worst_time}


@dataclass(frozen=True)
class Reduction:
    """What :func:`reduce_with_report` did: the result and per-track figures."""

    animation: Animation
    tracks: tuple
    tolerance: float
    shell: float
    method: str
    space: str
    reference: str
    checked_times: int

    @property
    def keys_in(self) -> int:
        return sum(t.keys_in for t in self.tracks)

    @property
    def keys_out(self) -> int:
        return sum(t.keys_out for t in self.tracks)

    @property
    def max_error(self) -> float:
        return max((t.max_error for t in self.tracks), default=0.0)

    def as_dict(self) -> dict:
        return {"tolerance": self.tolerance, "shell": self.shell, "method": self.method, "space": self.space,
                "reference": self.reference, "checkedTimes": self.checked_times, "keysIn": self.keys_in,
                "keysOut": self.keys_out, "maxError": self.max_error, "tracks": [t.as_dict() for t in self.tracks]}


#: The search holds each track a hair inside its share, so that rounding in the
#: independent re-measurement (another evaluation order) cannot exceed D.
BUDGET_MARGIN = 1e-9


def _budgets(f, tolerance: float) -> np.ndarray:
    # Every track may use all of D; a track with descendants must also keep D
    # at their vertices, so a child keeping all its keys is within D.  (Shares
    # D·((depth+1)/(depth+1+height))^p measured no better on bench/reduce.py.)
    return np.full(len(f.depth), tolerance * (1.0 - BUDGET_MARGIN))


def _groups(tracks, f) -> list[np.ndarray]:
    """Whole trees batched so tracks × checked times stays near GROUP_SAMPLES."""
    out, current, size = [], [], 0
    for tree in f.trees():
        cost = len(tree) * 2 * max(tracks[j].key_count for j in tree)
        if current and size + cost > GROUP_SAMPLES:
            out.append(np.concatenate(current))
            current, size = [], 0
        current.append(tree)
        size += cost
    if current:
        out.append(np.concatenate(current))
    return out


def _checked_times(tracks) -> np.ndarray:
    t = np.unique(np.concatenate([tr.times for tr in tracks]))
    return np.union1d(t, 0.5 * (t[:-1] + t[1:]))


def _offsets(animation: Animation, members, grid, world: bool) -> dict:
    """row -> (G, 3, 4): the static or animated prims between a USD track and its parent track (or the
    stage root) that are not tracks themselves, as OpenUSD composes them (:mod:`keybake.world`)."""
    if not world:
        return {}
    from .world import usd_chain, usd_stage

    stage = usd_stage(animation)
    if stage is None:
        return {}
    names = {t.name for t in animation.tracks if t.joint is None}
    out = {}
    for i, j in enumerate(members):
        track = animation.tracks[j]
        if track.joint is not None:
            continue  # joint space
        _, chain = usd_chain(stage, track.name, names, grid)
        if not np.allclose(chain, np.eye(4), rtol=0, atol=0):
            out[i] = np.ascontiguousarray(chain[:, :3, :])
    return out


def _reference(tracks, members, f, grid, reference, shell, offsets=None):
    """Reference world maps (12, n·G) of a group (rows = ``members``; component-major, row r at grid
    index g in column r·G + g), their parent rows, and each inner track's descendants: origins in its
    frame (G, k, 3) and the chain's stretch (G, k).

    ``offsets`` (row -> (G, 3, 4)) are applied before each track's local map (the prims between it and its
    parent track)."""
    g, n = len(grid), len(members)
    local, stretch = np.empty((12, n * g)), np.empty((n, g))
    per = max(1, EVALUATE_SAMPLES // max(g, 1))
    for lo in range(0, n, per):  # blocks, so the (P, 3)/(P, 4) buffers stay small
        block = [tracks[j] for j in members[lo:lo + per]]
        t, r, s, _ = evaluate(block, grid, method=reference)
        local[:, lo * g:(lo + len(block)) * g] = soa_from_trs(t.reshape(-1, 3), r.reshape(-1, 4), s.reshape(-1, 3))
        stretch[lo:lo + len(block)] = np.abs(s).max(axis=-1)
    for i, c in (offsets or {}).items():
        cols = slice(i * g, (i + 1) * g)
        local[:, cols] = soa_compose(soa_from_affine(c), local[:, cols])
        stretch[i] *= np.linalg.norm(c[:, :, :3], axis=(1, 2), ord=2)  # the offset's own stretch
    row = {int(j): i for i, j in enumerate(members)}
    parent_row = np.array([row.get(int(f.parent[j]), -1) for j in members], dtype=np.intp)
    if not (parent_row >= 0).any():
        return local, parent_row, {}
    world = local.copy()
    for level in f.levels(members):  # parents first: each level composes with the one above, all at once
        rows = np.array([row[int(j)] for j in level], dtype=np.intp)
        rows = rows[parent_row[rows] >= 0]
        if rows.size:
            cols = (rows[:, None] * g + np.arange(g)).reshape(-1)
            pcols = (parent_row[rows][:, None] * g + np.arange(g)).reshape(-1)
            world[:, cols] = soa_compose(world[:, pcols], local[:, cols])
    return world, parent_row, _descendants(local, g, stretch, parent_row)


def _descendants(local, g, stretch, parent_row) -> dict:
    """row -> (origins (G, k, 3), stretch (G, k)) of every descendant, in the row's frame.

    ``local`` (12, n·G) are the rows' local maps, ``stretch`` (n, G) the largest
    |scale| of each.  A descendant's vertex ``o + C v`` (``|v| = R``) lies
    within ``R·stretch`` of its origin ``o``: ``stretch`` is the product of the
    largest |scale| along the chain of local maps ``C`` down to it.
    """
    pending, below = {}, {}
    for i in reversed(range(len(parent_row))):  # every child has a later row than its parent
        if i in pending:  # all of i's children are done
            pts, st = pending.pop(i)
            below[i] = (np.concatenate(pts, axis=1), np.concatenate(st, axis=1))
        p = parent_row[i]
        if p < 0:
            continue
        m = local[:, i * g:(i + 1) * g].T.reshape(g, 3, 4)
        pts, st = pending.setdefault(p, ([], []))
        pts.append(m[:, None, :, 3])  # the child's own origin
        st.append(stretch[i][:, None])
        if i in below:  # and its descendants, carried by its local map
            x, k = below[i]
            pts.append(np.einsum("gij,gkj->gki", m[:, :, :3], x) + m[:, None, :, 3])
            st.append(stretch[i][:, None] * k)
    return below


def _reduce_group(animation, members, f, budgets, shell, method, reference, method_name, world):
    tracks = animation.tracks
    grid = _checked_times([tracks[j] for j in members])
    offsets = _offsets(animation, members, grid, world)
    ref, parent_row, below = _reference(tracks, members, f, grid, reference, shell, offsets)
    world_maps = np.empty_like(ref)
    out = {}
    err = np.empty((len(members), len(grid)))  # the re-evaluated result's shell error
    row_of = {int(j): i for i, j in enumerate(members)}
    for level_members in f.levels(members):
        rows = np.array([row_of[int(j)] for j in level_members], dtype=np.intp)
        level = Level.build([tracks[j] for j in level_members], rows, parent_row[rows], budgets[level_members],
                            grid, ref, world_maps, [below.get(int(i)) for i in rows], shell, method,
                            [offsets.get(int(i)) for i in rows])
        keep = refine(level, search(level), merge, track_errors)
        reduced, err[rows] = repair(level, keep, evaluate, method_name)
        for j, tr in zip(level_members, reduced):
            out[int(j)] = tr
    worst = np.argmax(np.where(np.isnan(err), np.inf, err), axis=1)
    figures = {int(j): (float(err[i, worst[i]]), float(grid[worst[i]])) for i, j in enumerate(members)}
    return out, figures, len(grid)


def measure_errors(original: Animation, result: Animation, *, shell: float, method="slerp", space="world",
                   reference=None) -> list[tuple[float, float]]:
    """World- (or local-) space shell error of ``result`` against ``original``, per track.

    Both are evaluated from scratch at the checked times of ``original``
    (every key time of a hierarchy plus the midpoints): ``original`` with
    ``reference`` (default ``method``), ``result`` with ``method``; each
    is composed through its parents.  Tracks are matched by position.

    Returns
    -------
    list of (max_error, worst_time)
        One per track, scene units and time code.
    """
    shell = check_tolerances(shell=shell)["shell"]
    method = get_method(method).name
    reference = method if reference is None else get_method(reference).name
    f = forest(original.tracks, world=space == "world")
    out = [None] * len(original.tracks)
    for members in _groups(original.tracks, f):
        grid = _checked_times([original.tracks[j] for j in members])
        offsets = _offsets(original, members, grid, space == "world")
        ref = _reference(original.tracks, members, f, grid, reference, shell, offsets)[0]
        got = _reference(result.tracks, members, f, grid, method, shell, offsets)[0]
        err = soa_shell_error(got - ref, shell).reshape(len(members), len(grid))
        for i, j in enumerate(members):
            worst = int(np.argmax(np.where(np.isnan(err[i]), np.inf, err[i])))
            out[j] = (float(err[i, worst]) if np.isfinite(err[i, worst]) else float("inf"), float(grid[worst]))
    return out


def _subset(track, times):
    idx = np.flatnonzero(np.isin(track.times, times))
    if idx.size == track.key_count:
        return track
    euler = None if track.euler is None else track.euler[idx]
    return track.with_keys(track.times[idx], track.translation[idx], track.rotation[idx], track.scale[idx], euler=euler)


def _share_joint_times(original, result, figures, tolerance, **measure):
    """Joints of one SkelAnimation keep the same key times (USD stores them as one array per time).

    Each joint gets the union of the group's kept times; the result is then
    measured again from scratch, and the original keys around any time beyond
    the tolerance are put back for the whole group, until none is.
    """
    groups = {}
    for j, tr in enumerate(original.tracks):
        if tr.joint is not None:
            groups.setdefault(tr.name, []).append(j)
    groups = [g for g in groups.values() if len(g) > 1]
    if not groups:
        return result, figures
    shared = [np.unique(np.concatenate([result.tracks[j].times for j in g])) for g in groups]
    while True:
        tracks = list(result.tracks)
        for g, times in zip(groups, shared):
            for j in g:
                tracks[j] = _subset(original.tracks[j], times)
        result = result.replace(tracks=tuple(tracks))
        figures = dict(enumerate(measure_errors(original, result, **measure)))
        grown = False
        for i, g in enumerate(groups):
            for j in g:
                err, at = figures[j]
                if err <= tolerance:
                    continue
                times = original.tracks[j].times
                k = int(np.clip(np.searchsorted(times, at, side="right") - 1, 0, len(times) - 1))
                extra = times[[k, min(k + 1, len(times) - 1)]]
                grown |= not np.isin(extra, shared[i]).all()
                shared[i] = np.union1d(shared[i], extra)
        if not grown:
            return result, figures


def reduce_with_report(animation: Animation, tolerance=None, shell=None, method="slerp", space="world",
                       reference=None) -> Reduction:
    """:func:`reduce`, returning the result with per-track figures (:class:`Reduction`)."""
    tolerance = default_tolerance(animation) if tolerance is None else tolerance
    shell = default_shell(animation) if shell is None else shell
    tol = check_tolerances(tolerance=tolerance, shell=shell)
    tolerance, shell = tol["tolerance"], tol["shell"]
    expect_choice(space, SPACES, "space")
    meth = get_method(method)
    method_name = meth.name
    reference = method_name if reference is None else get_method(reference).name
    tracks = animation.tracks
    if not tracks:
        return Reduction(animation, (), tolerance, shell, method_name, space, reference, 0)
    f = forest(tracks, world=space == "world")
    budgets = _budgets(f, tolerance)
    reduced, figures, checked = {}, {}, 0
    for members in _groups(tracks, f):
        out, figs, n_checked = _reduce_group(animation, members, f, budgets, shell, meth, reference, method_name,
                                             space == "world")
        reduced.update(out)
        figures.update(figs)
        checked = max(checked, n_checked)
    result = animation.replace(tracks=tuple(reduced[j] for j in range(len(tracks))))
    result, figures = _share_joint_times(animation, result, figures, tolerance, shell=shell, method=method_name,
                                         space=space, reference=reference)
    reduced = dict(enumerate(result.tracks))
    rows = []
    for j, tr in enumerate(tracks):
        err, at = figures[j]
        if not err <= tolerance:
            raise KeybakeError(f"reduce exceeded its tolerance ({err:.6g} > {tolerance:.6g}); this is a bug",
                               track=tr.label, time=at, param="tolerance")
        rows.append(TrackReduction(tr.label, tr.key_count, reduced[j].key_count, float(budgets[j]), err, at))
    return Reduction(result, tuple(rows), tolerance, shell, method_name, space, reference, checked)


def reduce(animation: Animation, tolerance=None, shell=None, method="slerp", space="world",
           reference=None) -> Animation:
    """Keep the fewest keys of each track that stay within ``tolerance`` of the input.

    Parameters
    ----------
    animation : Animation
    tolerance : float, optional
        D, scene units: the largest allowed displacement of any virtual
        vertex at any checked time.  Default 1e-4 m (0.1 mm) in scene units
        (:func:`default_tolerance`).
    shell : float, optional
        R > 0, scene units: the virtual vertices are ±R along each local axis
        of a track.  Default 3 cm in scene units (:func:`default_shell`): 3
        for the default metersPerUnit 0.01.
    method : str or Method
        How the result is evaluated between its keys (any registered method).
    space : {"world", "local"}
        "world" measures through the ``parent`` links (a child's error
        includes its ancestors' reductions); "local" measures each track in
        its parent's frame.
    reference : str or Method, optional
        How the input is evaluated for comparison (default: ``method``;
        e.g. "source" to compare with the source file's own evaluation).

    Returns
    -------
    Animation
        The same tracks, each with a subset of its keys (the first always
        kept); timing and metadata unchanged.

    Raises
    ------
    KeybakeError
        A tolerance that is negative or not finite, a shell radius <= 0
        (``param`` names it), an unknown method or space, or a tolerance
        that even every key misses (``method`` and ``reference`` differ).
    """
    return reduce_with_report(animation, tolerance, shell, method, space, reference).animation
