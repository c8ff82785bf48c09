"""``diff``: how far two animations are apart, track by track.

Both sides are evaluated at the union of their key times plus every
interval's midpoint, so motion between one side's keys is caught whichever
file is A (a static bake of a spinning source differs at the midpoints).
Tolerances are checked here (finite, >= 0; the shell radius > 0), each result
says which tolerance failed, by how much and at which time, and a track found
on one side only carries no numbers (None) rather than a sentinel.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from .errors import KeybakeError, warn
from .matrix import matrix_from_trs
from .model import Animation
from .quaternion import quat_angle
from .resample import evaluate

__all__ = [
    "DIFF_DEFAULTS", "DIFF_MEASURES", "diff_animations", "diff_times", "check_tolerances",
    "shell_points", "hull_points", "mesh_hull_points", "TrackDiff", "Failure",
]

#: The CLI's defaults: rotation in degrees, the others in scene units (scale absolute).
DIFF_DEFAULTS = dict(method="slerp", rot_tol=1e-3, pos_tol=1e-5, scale_tol=1e-5, dist_tol=1e-5, shell=None, mesh_points=None)

#: Measure -> (TrackDiff attribute, JSON field, tolerance parameter).
DIFF_MEASURES = {
    "rot_deg": ("rotDeg", "rot_tol"),
    "pos": ("pos", "pos_tol"),
    "scale": ("scale", "scale_tol"),
    "shell": ("shell", "dist_tol"),
    "mesh": ("mesh", "dist_tol"),
}

#: Point displacements are computed this many (sample, point) pairs at a time.
_POINT_BUDGET = 1 << 20


def _json_number(x):
    """A float for strict JSON: None for a missing or non-finite value."""
    return float(x) if x is not None and math.isfinite(x) else None


@dataclass(frozen=True)
class Failure:
    """One tolerance a track exceeds: ``value`` (None if not finite) > ``tolerance`` at ``time``."""

    measure: str
    param: str
    tolerance: float
    value: float | None
    time: float | None

    @property
    def excess(self) -> float | None:
        return None if self.value is None else self.value - self.tolerance

    def as_dict(self) -> dict:
        return {"measure": DIFF_MEASURES[self.measure][0], "param": self.param, "tolerance": self.tolerance,
                "value": self.value, "excess": _json_number(self.excess), "time": self.time}


@dataclass(frozen=True)
class TrackDiff:
    """Worst errors of one track over the compared times (None where not measured).

    ``rot_deg`` is degrees, ``pos``/``shell``/``mesh`` scene units, ``scale``
    absolute; ``worst_time`` maps each measured attribute to the time code of
    its worst value; ``failures`` lists the tolerances exceeded.  A track on
    one side only has ``missing`` ("only in A" / "only in B"), no numbers,
    and counts as different.
    """

    label: str
    samples: int
    rot_deg: float | None = None
    pos: float | None = None
    scale: float | None = None
    shell: float | None = None
    mesh: float | None = None
    missing: str | None = None
    name: str | None = None
    joint: str | None = None
    keys_a: int = 0
    keys_b: int = 0
    start: float | None = None
    end: float | None = None
    worst_time: dict = field(default_factory=dict)
    failures: tuple = ()

    @property
    def different(self) -> bool:
        return bool(self.missing) or bool(self.failures)

    def exceeds(self, rot_tol, pos_tol, scale_tol, dist_tol) -> bool:
        """Whether this track is beyond these tolerances (checked as in :func:`check_tolerances`)."""
        tols = check_tolerances(rot_tol=rot_tol, pos_tol=pos_tol, scale_tol=scale_tol, dist_tol=dist_tol)
        return bool(self.missing) or bool(_failures(self, tols))

    def as_dict(self) -> dict:
        """Strict-JSON form (no NaN/Infinity); names shared with ``inspect --json``: name, joint, start, end."""
        out = {"name": self.name, "joint": self.joint, "label": self.label, "missing": self.missing,
               "different": self.different, "keysA": self.keys_a, "keysB": self.keys_b,
               "samples": self.samples, "start": self.start, "end": self.end}
        for attr, (key, _) in DIFF_MEASURES.items():
            value = getattr(self, attr)
            if value is not None or attr in ("rot_deg", "pos", "scale"):
                out[key] = _json_number(value)
        out["worstTime"] = {DIFF_MEASURES[k][0]: v for k, v in self.worst_time.items()}
        out["failed"] = [f.as_dict() for f in self.failures]
        return out


def check_tolerances(**tolerances) -> dict:
    """Validate tolerances by library name; return them as floats.

    ``rot_tol``, ``pos_tol``, ``scale_tol``, ``dist_tol`` must be finite and
    >= 0, ``shell`` (if not None) finite and > 0.

    Raises
    ------
    KeybakeError
        With ``param`` set to the offending name.
    """
    out = {}
    for name, value in tolerances.items():
        if value is None and name == "shell":
            out[name] = None
            continue
        try:
            x = float(value)
        except (TypeError, ValueError):
            raise KeybakeError(f"expected a number, got {value!r}", param=name) from None
        positive = name == "shell"
        if not math.isfinite(x) or (x <= 0 if positive else x < 0):
            what = "a finite distance > 0" if positive else "a finite number >= 0"
            raise KeybakeError(f"expected {what}, got {x:g}", param=name)
        out[name] = x
    return out


def shell_points(radius: float) -> np.ndarray:
    """The six virtual vertices ±R on each axis (ACL's shell metric), shape (6, 3)."""
    radius = check_tolerances(shell=radius)["shell"]
    return np.concatenate([np.eye(3), -np.eye(3)]) * radius


def diff_times(times_a, times_b) -> np.ndarray:
    """Sorted union of two key-time arrays plus each interval's midpoint, shape (m,)."""
    t = np.union1d(np.asarray(times_a, dtype=np.float64), np.asarray(times_b, dtype=np.float64))
    mids = 0.5 * (t[:-1] + t[1:])
    return np.union1d(t, mids)


def hull_points(vertices) -> np.ndarray:
    """Convex-hull vertices of a point set, shape (k, 3).

    The displacement between two affine maps is convex in the point, so its
    maximum over a mesh is reached at a hull vertex.
    """
    import trimesh

    pts = np.asarray(vertices, dtype=np.float64)
    try:
        return np.asarray(trimesh.convex.convex_hull(pts).vertices)
    except Exception:  # degenerate (flat) meshes have no 3-D hull: use every vertex
        return pts


def _displacements(ma, mb, points) -> np.ndarray:
    """Per sample, the largest |M_A p − M_B p| over ``points`` (k, 3); shape (m,)."""
    d = (ma - mb)[:, :3, :]  # (m, 3, 4) difference of the affine maps
    out = np.empty(len(d))
    chunk = max(1, _POINT_BUDGET // max(1, len(points)))
    for lo in range(0, len(d), chunk):
        blk = d[lo:lo + chunk]
        disp = np.einsum("mij,kj->mki", blk[:, :, :3], points) + blk[:, None, :, 3]
        out[lo:lo + chunk] = np.sqrt(np.max(np.sum(disp * disp, axis=-1), axis=1))
    return out


def _failures(d: TrackDiff, tols: dict) -> tuple:
    found = []
    for attr, (_, param) in DIFF_MEASURES.items():
        value = getattr(d, attr)
        if value is None:
            continue
        if not value <= tols[param]:  # NaN/inf (overflowed differences) fail too
            found.append(Failure(attr, param, tols[param], _json_number(value), d.worst_time.get(attr)))
    return tuple(found)


def _measures(ta, tb, times, method, shell_pts, mesh_points) -> dict:
    """Per-sample errors of ``tb`` against ``ta`` at ``times``: attribute -> (m,) array."""
    (t_a, r_a, s_a, _), (t_b, r_b, s_b, _) = (
        (x[0] if x is not None else None for x in evaluate([tr], times, method=method)) for tr in (ta, tb))
    with np.errstate(over="ignore", invalid="ignore"):  # huge coordinates: inf, reported as failing
        per = {"rot_deg": np.degrees(quat_angle(r_a, r_b)),
               "pos": np.linalg.norm(t_a - t_b, axis=1),
               "scale": np.abs(s_a - s_b).max(axis=1)}
        if shell_pts is not None or mesh_points is not None:
            ma, mb = matrix_from_trs(t_a, r_a, s_a), matrix_from_trs(t_b, r_b, s_b)
            if shell_pts is not None:
                per["shell"] = _displacements(ma, mb, shell_pts)
            if mesh_points is not None:
                per["mesh"] = _displacements(ma, mb, mesh_points)
    return per


def _worst(values: np.ndarray) -> int:
    """Index of the largest value, NaN counting as the largest."""
    nan = np.isnan(values)
    return int(np.argmax(nan)) if nan.any() else int(np.argmax(values))


def diff_animations(a: Animation, b: Animation, *, method: str = DIFF_DEFAULTS["method"],
                    rot_tol: float = DIFF_DEFAULTS["rot_tol"], pos_tol: float = DIFF_DEFAULTS["pos_tol"],
                    scale_tol: float = DIFF_DEFAULTS["scale_tol"], dist_tol: float = DIFF_DEFAULTS["dist_tol"],
                    shell: float | None = None, mesh_points=None) -> list[TrackDiff]:
    """Compare ``b`` with ``a``, track by track, at :func:`diff_times` of each pair.

    Parameters
    ----------
    a, b : Animation
        Tracks are matched by label (``name`` or ``name[joint]``).
    method : str
        How both sides are evaluated between their keys (outside its own
        range a track holds its end keys).
    rot_tol, pos_tol, scale_tol, dist_tol : float
        Tolerances (degrees; scene units; absolute; scene units for
        ``shell``/``mesh``), finite and >= 0.
    shell : float, optional
        Also measure the displacement of :func:`shell_points` (radius R > 0).
    mesh_points : ndarray, shape (k, 3), optional
        Also measure the displacement of these points (e.g. hull vertices).

    Returns
    -------
    list of TrackDiff
        A's tracks in order, then those only in B.

    Raises
    ------
    KeybakeError
        A tolerance that is negative, NaN or infinite (``param`` names it).
    """
    tols = check_tolerances(rot_tol=rot_tol, pos_tol=pos_tol, scale_tol=scale_tol, dist_tol=dist_tol, shell=shell)
    _warn_mixed_spaces(a, b)
    shell_pts = None if shell is None else shell_points(shell)
    if mesh_points is not None:
        mesh_points = np.asarray(mesh_points, dtype=np.float64)
    by_label = {t.label: t for t in b.tracks}
    out = []
    for ta in a.tracks:
        tb = by_label.pop(ta.label, None)
        if tb is None:
            out.append(TrackDiff(ta.label, 0, missing="only in A", name=ta.name, joint=ta.joint, keys_a=ta.key_count))
            continue
        times = diff_times(ta.times, tb.times)
        per = _measures(ta, tb, times, method, shell_pts, mesh_points)
        worst = {k: _worst(v) for k, v in per.items()}
        d = TrackDiff(ta.label, len(times), name=ta.name, joint=ta.joint, keys_a=ta.key_count, keys_b=tb.key_count,
                      start=float(times[0]), end=float(times[-1]),
                      worst_time={k: float(times[i]) for k, i in worst.items()},
                      **{k: float(v[worst[k]]) for k, v in per.items()})
        out.append(_with_failures(d, tols))
    for label, tb in by_label.items():
        out.append(TrackDiff(label, 0, missing="only in B", name=tb.name, joint=tb.joint, keys_b=tb.key_count))
    return out


def _warn_mixed_spaces(a: Animation, b: Animation) -> None:
    """A local-space side against a world-space one: tracks under a parent are not the same quantity."""
    if a.space == b.space:
        return
    local = a if a.space == "local" else b
    nested = [t.label for t in local.tracks if t.parent]
    if nested:
        side = "A" if local is a else "B"
        warn(f"A is {a.space}-space and B is {b.space}-space: {len(nested)} track(s) of {side} have a parent "
             f"(first {nested[0]}) and are compared local against world (bake both with the same space)")


def _with_failures(d: TrackDiff, tols: dict) -> TrackDiff:
    return replace(d, failures=_failures(d, tols))


def mesh_hull_points(path: str) -> np.ndarray:
    """Hull vertices (k, 3) of any mesh trimesh loads (OBJ, PLY, STL, GLB…).

    Vertices without faces (a point cloud, a 2-vertex OBJ) are measured as
    they are.  A missing, unreadable or device path is refused in keybake's
    own words before trimesh sees it.
    """
    import trimesh

    from .formats.bounded import check_readable

    check_readable(path)
    try:
        mesh = trimesh.load(path, force="mesh")
        vertices = np.asarray(getattr(mesh, "vertices", np.zeros((0, 3))))
        if vertices.size == 0:  # force="mesh" keeps only vertices that faces use
            vertices = np.asarray(getattr(trimesh.load(path), "vertices", np.zeros((0, 3))))
    except Exception as e:  # trimesh raises many types for bad files
        raise KeybakeError(f"cannot load mesh: {e}", file=path) from None
    vertices = vertices.reshape(-1, 3) if vertices.size else np.zeros((0, 3))
    if vertices.size == 0:
        raise KeybakeError("expected a mesh with vertices, got none", file=path)
    return hull_points(vertices)
