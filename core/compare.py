"""``diff``: how far two animations are apart, track by track."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import KeybakeError
from .matrix import matrix_from_trs
from .model import Animation
from .quaternion import quat_angle
from .resample import evaluate

__all__ = ["DIFF_DEFAULTS", "diff_animations", "shell_points", "hull_points", "mesh_hull_points", "TrackDiff"]

DIFF_DEFAULTS = dict(method="slerp", rot_tol=1e-3, pos_tol=1e-5, scale_tol=1e-5, dist_tol=1e-5, shell=None, mesh_points=None)

#: Samples per block when measuring point displacements.
_POINT_CHUNK = 1 << 16


@dataclass(frozen=True)
class TrackDiff:
    """Worst errors of one track over A's sample times (None where not measured)."""

    label: str
    samples: int
    rot_deg: float
    pos: float
    scale: float
    shell: float | None = None
    mesh: float | None = None
    missing: str | None = None

    def exceeds(self, rot_tol, pos_tol, scale_tol, dist_tol) -> bool:
        if self.missing:
            return True
        over = self.rot_deg > rot_tol or self.pos > pos_tol or self.scale > scale_tol
        return over or any(d is not None and d > dist_tol for d in (self.shell, self.mesh))

    def as_dict(self) -> dict:
        return {k: v for k, v in self.__dict__.items() if v is not None}


def shell_points(radius: float) -> np.ndarray:
    """The six virtual vertices ±R on each axis (ACL's shell metric), shape (6, 3)."""
    if not (np.isfinite(radius) and radius > 0):
        raise KeybakeError(f"--shell: expected a positive distance, got {radius:g}")
    return np.concatenate([np.eye(3), -np.eye(3)]) * float(radius)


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


def _max_displacement(ma, mb, points) -> float:
    d = (ma - mb)[:, :3, :]  # (m, 3, 4) difference of the affine maps
    worst = 0.0
    for lo in range(0, len(d), _POINT_CHUNK):
        blk = d[lo:lo + _POINT_CHUNK]
        disp = np.einsum("mij,kj->mki", blk[:, :, :3], points) + blk[:, None, :, 3]
        worst = max(worst, float(np.sqrt(np.max(np.sum(disp * disp, axis=-1)))))
    return worst


def diff_animations(a: Animation, b: Animation, *, method: str = "slerp", shell: float | None = None,
                    mesh_points=None) -> list[TrackDiff]:
    """Compare ``b`` with ``a`` at ``a``'s sample times, track by track.

    Parameters
    ----------
    a, b : Animation
        Tracks are matched by label (``name`` or ``name[joint]``).
    method : str
        How ``b`` is evaluated between its keys.
    shell : float, optional
        Also measure the displacement of :func:`shell_points` (radius R).
    mesh_points : ndarray, shape (k, 3), optional
        Also measure the displacement of these points (e.g. hull vertices).

    Returns
    -------
    list of TrackDiff
        ``rot_deg`` in degrees; ``pos``, ``shell``, ``mesh`` in scene units.
    """
    shell_pts = None if shell is None else shell_points(shell)
    by_label = {t.label: t for t in b.tracks}
    out = []
    for ta in a.tracks:
        tb = by_label.pop(ta.label, None)
        if tb is None:
            out.append(TrackDiff(ta.label, ta.key_count, np.inf, np.inf, np.inf, missing="only in A"))
            continue
        t, r, s, _ = (x[0] if x is not None else None for x in evaluate([tb], ta.times, method=method))
        rot = float(np.degrees(quat_angle(ta.rotation, r)).max())
        pos = float(np.linalg.norm(ta.translation - t, axis=1).max())
        scl = float(np.abs(ta.scale - s).max())
        extra = {}
        if shell_pts is not None or mesh_points is not None:
            ma = matrix_from_trs(ta.translation, ta.rotation, ta.scale)
            mb = matrix_from_trs(t, r, s)
            if shell_pts is not None:
                extra["shell"] = _max_displacement(ma, mb, shell_pts)
            if mesh_points is not None:
                extra["mesh"] = _max_displacement(ma, mb, np.asarray(mesh_points, dtype=np.float64))
        out.append(TrackDiff(ta.label, ta.key_count, rot, pos, scl, **extra))
    for label, tb in by_label.items():
        out.append(TrackDiff(label, 0, np.inf, np.inf, np.inf, missing="only in B"))
    return out


def mesh_hull_points(path: str) -> np.ndarray:
    """Hull vertices (k, 3) of any mesh trimesh loads (OBJ, PLY, STL, GLB…)."""
    import trimesh

    try:
        mesh = trimesh.load(path, force="mesh")
    except Exception as e:  # trimesh raises many types for bad files
        raise KeybakeError(f"cannot load mesh: {e}", file=path) from None
    vertices = np.asarray(getattr(mesh, "vertices", np.zeros((0, 3))))
    if vertices.size == 0:
        raise KeybakeError("expected a mesh with vertices, got none", file=path)
    return hull_points(vertices)
