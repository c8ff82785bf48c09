"""Bake the skinned meshes of a USD stage at any sample times.

The joints' local transforms come either from keybake's own reader and
interpolation (``method`` = any registered method: the SkelAnimation's
keys, evaluated with slerp, screw, …) or, for ``method="source"``, from
UsdSkel's own evaluation (``SkeletonQuery.ComputeJointLocalTransforms``,
which is what ``UsdSkel.BakeSkinning`` uses).  Then (see :mod:`.usd`)
skeleton-space composition, skinning matrices, the blend
(:func:`keybake.skin.lbs` / :func:`keybake.skin.dqs`, or each prim's own
``primvars:skel:skinningMethod`` for ``skinning="source"``) and the move
into the requested space.  Points are computed block by block when they are
written (:class:`~keybake.skin.result.SkinBake`).
"""
from __future__ import annotations

import os

import numpy as np
from pxr import Usd

from ..errors import KeybakeError, expect_choice, warn
from ..formats.usd.diagnostics import captured_diagnostics, open_stage
from ..formats.usd.read import read_usd
from ..matrix import matrix_from_trs
from ..model import Track
from . import SKINNING_CHOICES
from .blend import DEFAULT_BLOCK, dqs, inverse_transpose, lbs, unit
from .result import SPACES, SkinBake, SkinPrim, Windowed, sample_times
from .usd import find_rigs, gprim_from_skel, skel_space, skel_to_world

__all__ = ["bake_skinning", "SkinBake", "SKINNING_CHOICES"]

_BLEND = {"lbs": lbs, "dqs": dqs}


def _locals_from_tracks(rig, joints: dict, ss: slice, n: int) -> np.ndarray:
    """(n, J, 4, 4) joint-local transforms of samples ``ss`` from keybake's baked joint tracks, rest pose elsewhere."""
    local = np.broadcast_to(rig.rest, (n,) + rig.rest.shape).copy()
    for j, name in enumerate(rig.joints):
        track = joints.get((rig.anim, name)) if rig.anim_joint[j] >= 0 else None
        if track is not None:
            local[:, j] = matrix_from_trs(track.translation[ss], track.rotation[ss], track.scale[ss])
    return local


def _locals_from_usdskel(rig, times) -> np.ndarray:
    """(S, J, 4, 4) joint-local transforms exactly as UsdSkel evaluates them (``method="source"``)."""
    rows = [rig.query.ComputeJointLocalTransforms(Usd.TimeCode(float(t))) for t in times]
    return np.swapaxes(np.array(rows, dtype=np.float64).reshape(len(times), -1, 4, 4), -1, -2)


def _apply(m: np.ndarray, pts: np.ndarray) -> np.ndarray:
    """(S, 4, 4) affine matrices applied to (S, V, 3) points."""
    return np.einsum("sij,svj->svi", m[:, :3, :3], pts) + m[:, None, :3, 3]


class _RigJob:
    """How to skin one rig's prims for any run of samples (joint matrices computed per block)."""

    def __init__(self, stage, rig, times, method: str, joints: dict, space: str, block: int):
        self.stage, self.rig, self.times, self.method = stage, rig, times, method
        self.joints, self.space, self.block = joints, space, block
        self.matrices = Windowed(self._matrices, len(times))

    def _matrices(self, ss: slice) -> np.ndarray:
        """Skinning matrices (len, J, 4, 4) ``skel_j · bind_j⁻¹`` of samples ``ss``."""
        times = self.times[ss]
        local = (_locals_from_usdskel(self.rig, times) if self.method == "source"
                 else _locals_from_tracks(self.rig, self.joints, ss, len(times)))
        return skel_space(self.rig, local) @ np.linalg.inv(self.rig.bind)

    def to_space(self, prim, ss: slice) -> np.ndarray:
        """(len, 4, 4) from skeleton space to the bake's space (identity for ``skel``)."""
        times = self.times[ss]
        if self.space == "prim":
            return gprim_from_skel(self.stage, self.rig.skeleton, prim.path, times)
        if self.space == "world":
            return skel_to_world(self.stage, self.rig.skeleton, times)
        return np.broadcast_to(np.eye(4), (len(times), 4, 4))

    def skel_points(self, prim, kind: str, ss: slice) -> np.ndarray:
        """Skinned points (len, V, 3) in skeleton space: blend shapes, then geomBind, then the blend."""
        rest = prim.points if prim.blend_shapes is None else prim.blend_shapes.apply(prim.points, self.times[ss])
        rest = rest @ prim.geom_bind[:3, :3].T + prim.geom_bind[:3, 3]
        return _BLEND[kind](rest, prim.joint_indices, prim.weights, self.matrices(ss), block=self.block)

    def points(self, prim, kind: str):
        return lambda ss: _apply(self.to_space(prim, ss), self.skel_points(prim, kind, ss))

    def normals(self, prim, kind: str):
        """Normals skinned as UsdSkel does: by the inverse transposes, each normal with its point's influences.

        ``n_skel = unit(blend(N_j, geomBind⁻ᵀ n))`` (``n``: the rest normal plus
        the blend shapes' normalOffsets, vertex normals) with ``N_j = M_j⁻ᵀ`` (LBS,
        or DQS of the N_j), then ``n = G⁻ᵀ n_skel`` for ``G`` = skel to the
        bake's space (not renormalised, as UsdSkel.BakeSkinning leaves it).
        """
        pts = prim.normal_points
        shapes = prim.blend_shapes
        vertex = len(pts) == len(prim.points) and np.array_equal(pts, np.arange(len(pts)))
        shaped = shapes is not None and shapes.has_normal_offsets and vertex

        def compute(ss):
            rest = shapes.apply(prim.normals, self.times[ss], normals=True) if shaped else prim.normals
            rest = rest @ inverse_transpose(prim.geom_bind)[:3, :3].T
            skel_n = unit(_BLEND[kind](rest, prim.joint_indices[pts], prim.weights[pts],
                                        inverse_transpose(self.matrices(ss)), block=self.block))
            return np.einsum("sij,svj->svi", inverse_transpose(self.to_space(prim, ss))[:, :3, :3], skel_n)

        return compute

    def rigid_transform(self, prim, kind: str) -> np.ndarray:
        """A rigid prim's new local transform (S, 4, 4): its skinned frame, in its parent's space."""
        every = slice(0, len(self.times))
        skel_pts = self.skel_points(prim, kind, every)
        frame = np.zeros((len(self.times), 4, 4))
        frame[:, :3, :3] = np.swapaxes(skel_pts[:, 1:] - skel_pts[:, :1], 1, 2)
        frame[:, :3, 3] = skel_pts[:, 0]
        frame[:, 3, 3] = 1.0
        return gprim_from_skel(self.stage, self.rig.skeleton, prim.path, self.times, parent=True) @ frame


def bake_skinning(path, *, method: str = "slerp", skinning: str = "source", block: int = DEFAULT_BLOCK,
                  space: str = "prim", label: str | None = None, progress=None, **sampling) -> SkinBake:
    """Prepare the skinning of every skinned point-based prim of a USD stage at the sample times.

    Parameters
    ----------
    path : str
        The USD stage.
    method : str
        How the joints move between their keys: a key of
        :data:`keybake.methods.METHODS`, or ``"source"`` for UsdSkel's own
        evaluation (linear / slerp of the authored samples).
    skinning : {"source", "dqs", "lbs"}
        The blend; ``source`` honours each prim's ``primvars:skel:skinningMethod``.
    block : int
        (sample, vertex) pairs per block of the blend and of the output.
    space : {"prim", "world", "skel"}
        Space of the points: each prim's own (what an overlay needs), the
        world, or the Skeleton prim's space (``p_skel``: before
        ``skelLocalToWorld``).
    progress : callable, optional
        Called as ``progress(done, total)`` in (sample × point) pairs as
        blocks of points are computed.
    **sampling
        ``fps``, ``step``, ``times``, ``start``, ``end``, ``keep_keys``,
        ``extrapolate``, ``max_samples``: as for :func:`keybake.resample`.

    Returns
    -------
    SkinBake
        Points are computed when read or written (block by block); rigid
        prims' transforms are computed here.
    """
    expect_choice(skinning, SKINNING_CHOICES, "skinning")
    expect_choice(space, SPACES, "space")
    path = str(path)
    file = label or path
    stage = open_stage(path, file)
    with captured_diagnostics():
        rigs = find_rigs(stage, file)
    animation = read_usd(path, label=label)
    if label != "-":  # the overlay sublayers the file itself (stdin has none to point at)
        animation = animation.replace(source_path=os.path.abspath(path))
    if not rigs:
        raise KeybakeError("expected a SkelRoot binding a Skeleton to point-based prims, got none", file=file)
    anims = {r.anim for r in rigs}
    joint_anim = animation.replace(tracks=[t for t in animation.tracks if t.joint is not None and t.name in anims]
                                   + _blend_shape_keys(rigs))
    try:
        times, joints = sample_times(joint_anim if joint_anim.tracks else animation, method, sampling)
    except KeybakeError as err:
        raise err.with_context(file=file)
    bake = SkinBake(animation=animation, times=times, space=space, block=block, progress=progress)
    with captured_diagnostics():
        for rig in rigs:
            job = _RigJob(stage, rig, times, method, joints, space, block)
            for prim in rig.prims:
                if prim.normals_skipped:
                    warn(f"{prim.normals_skipped} are not deformed (only vertex and faceVarying normals are)",
                         file=file, track=prim.path)
                kind = prim.skinning if skinning == "source" else skinning
                if prim.rigid:
                    bake.skinning[prim.path] = kind
                    bake.transforms[prim.path] = job.rigid_transform(prim, kind)
                    continue
                bake.add(SkinPrim(path=prim.path, vertices=len(prim.points), points=job.points(prim, kind),
                                  normals=job.normals(prim, kind) if prim.normals is not None else None,
                                  skinning=kind))
    bake.roots = sorted({str(_skel_root(stage, p)) for p in (*bake.prims, *bake.transforms)} - {"None"})
    return bake


def _blend_shape_keys(rigs) -> list:
    """A stand-in track keyed at the blend-shape weights' time samples (they set the sample range too)."""
    keys = set()
    for rig in rigs:
        for prim in rig.prims:
            shapes = prim.blend_shapes
            if shapes is not None and shapes.anim is not None:
                keys.update(shapes.anim.GetBlendShapeWeightTimeSamples())
    if not keys:
        return []
    times = np.array(sorted(keys))
    return [Track(name="(blend shape weights)", times=times, translation=np.zeros(3), rotation=[1.0, 0, 0, 0],
                  scale=np.ones(3), source="UsdSkel blendShapeWeights time samples")]


def _skel_root(stage, path: str):
    """The SkelRoot above ``path`` (the prim whose skinning the overlay turns off)."""
    from pxr import UsdSkel

    prim = stage.GetPrimAtPath(path)
    while prim and not prim.IsPseudoRoot():
        if prim.IsA(UsdSkel.Root):
            return prim.GetPath()
        prim = prim.GetParent()
    return None
