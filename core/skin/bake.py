"""Bake the skinned meshes of a USD stage at any sample times.

The joints' local transforms come either from keybake's own reader and
interpolation (``method`` = any registered method: the SkelAnimation's
keys, evaluated with slerp, screw, …) or, for ``method="source"``, from
UsdSkel's own evaluation (``SkeletonQuery.ComputeJointLocalTransforms``,
which is what ``UsdSkel.BakeSkinning`` uses).  Then (see :mod:`.usd`)
skeleton-space composition, skinning matrices, the blend
(:func:`keybake.skin.lbs` / :func:`keybake.skin.dqs`, or each prim's own
``primvars:skel:skinningMethod`` for ``skinning="source"``) and the move
into the prim's space.
"""
from __future__ import annotations

import os
from dataclasses import dataclass, field

import numpy as np
from pxr import Usd

from ..errors import KeybakeError, warn
from ..formats.usd.diagnostics import captured_diagnostics, open_stage
from ..formats.usd.read import read_usd
from ..matrix import matrix_from_trs
from ..model import Animation
from ..resample import resample
from . import SKINNING_CHOICES
from .blend import DEFAULT_BLOCK, dqs, lbs
from .usd import find_rigs, gprim_from_skel, skel_space

__all__ = ["bake_skinning", "SkinBake", "SKINNING_CHOICES"]

_BLEND = {"lbs": lbs, "dqs": dqs}


@dataclass
class SkinBake:
    """Baked points: ``times`` (S,) and, per skinned prim path, points (S, V, 3) in the prim's own space
    (and ``normals`` (S, N, 3) where the prim has vertex or faceVarying normals);
    ``transforms``: per rigidly skinned prim that is not point-based, its new
    local transform (S, 4, 4), column-vector.

    ``animation`` carries the source's timing and metadata (and its path,
    which the overlay sublayers); ``roots`` are the SkelRoot paths whose
    skinning the overlay switches off (the points are already deformed).
    """

    animation: Animation
    times: np.ndarray
    points: dict = field(default_factory=dict)
    normals: dict = field(default_factory=dict)
    transforms: dict = field(default_factory=dict)
    skinning: dict = field(default_factory=dict)
    roots: list = field(default_factory=list)


def _sample_times(animation: Animation, method: str, options: dict) -> tuple[np.ndarray, dict]:
    """The sample times (resample's own rules and checks) and the joint tracks baked at them."""
    tracks = animation.tracks
    stand_in = method == "source"  # the times do not depend on the method: any evaluates them
    if not tracks:  # nothing animated: one sample at the start
        t0 = animation.start_time_code if animation.start_time_code is not None else 0.0
        return np.array([float(t0)]), {}
    baked = resample(animation, method="slerp" if stand_in else method, **options)
    times = np.asarray(baked.tracks[0].times)
    joints = {} if stand_in else {(t.name, t.joint): t for t in baked.tracks if t.joint is not None}
    return times, joints


def _locals_from_tracks(rig, joints: dict, n: int) -> np.ndarray:
    """(S, J, 4, 4) joint-local transforms from keybake's baked joint tracks, rest pose elsewhere."""
    local = np.broadcast_to(rig.rest, (n,) + rig.rest.shape).copy()
    for j, name in enumerate(rig.joints):
        track = joints.get((rig.anim, name)) if rig.anim_joint[j] >= 0 else None
        if track is not None:
            local[:, j] = matrix_from_trs(track.translation, track.rotation, track.scale)
    return local


def _locals_from_usdskel(rig, times) -> np.ndarray:
    """(S, J, 4, 4) joint-local transforms exactly as UsdSkel evaluates them (``method="source"``)."""
    rows = [rig.query.ComputeJointLocalTransforms(Usd.TimeCode(float(t))) for t in times]
    return np.swapaxes(np.array(rows, dtype=np.float64).reshape(len(times), -1, 4, 4), -1, -2)


def _inverse_transpose(m: np.ndarray) -> np.ndarray:
    """Direction matrices (..., 4, 4) of the 3×3 parts' inverse transposes (no translation): how normals move."""
    out = np.zeros(m.shape[:-2] + (4, 4))
    out[..., :3, :3] = np.swapaxes(np.linalg.inv(m[..., :3, :3]), -1, -2)
    out[..., 3, 3] = 1.0
    return out


def _unit(v: np.ndarray) -> np.ndarray:
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return v / np.where(n > 0, n, 1.0)


def _skin_normals(prim, kind: str, matrices, to_gprim, block: int) -> np.ndarray:
    """Normals (S, N, 3) skinned as UsdSkel does: by the inverse transposes, each normal with its point's influences.

    ``n_skel = unit(blend(N_j, geomBind⁻ᵀ n))`` with ``N_j = M_j⁻ᵀ`` (LBS, or
    DQS of the N_j), then ``n_gprim = G⁻ᵀ n_skel`` for ``G`` = skel to
    gprim space (not renormalised, as UsdSkel.BakeSkinning leaves it).
    """
    rest = prim.normals @ _inverse_transpose(prim.geom_bind)[:3, :3].T
    pts = prim.normal_points
    skel_n = _unit(_BLEND[kind](rest, prim.joint_indices[pts], prim.weights[pts], _inverse_transpose(matrices),
                                block=block))
    return np.einsum("sij,svj->svi", _inverse_transpose(to_gprim)[:, :3, :3], skel_n)


def bake_skinning(path, *, method: str = "slerp", skinning: str = "source", block: int = DEFAULT_BLOCK,
                  label: str | None = None, progress=None, **sampling) -> SkinBake:
    """Deform every skinned point-based prim of a USD stage at the sample times.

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
        (sample, vertex) pairs per block of the blend.
    progress : callable, optional
        Called as ``progress(done, total)`` in (sample × point) pairs after
        each prim (the command line draws a bar from it on a terminal).
    **sampling
        ``fps``, ``step``, ``times``, ``start``, ``end``, ``keep_keys``,
        ``extrapolate``, ``max_samples``: as for :func:`keybake.resample`.

    Returns
    -------
    SkinBake
    """
    if skinning not in SKINNING_CHOICES:
        raise KeybakeError(f"expected one of {', '.join(SKINNING_CHOICES)}, got {skinning!r}", param="skinning")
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
    joint_anim = animation.replace(tracks=[t for t in animation.tracks if t.joint is not None and t.name in anims])
    try:
        times, joints = _sample_times(joint_anim if joint_anim.tracks else animation, method, sampling)
    except KeybakeError as err:
        raise err.with_context(file=file)
    bake = SkinBake(animation=animation, times=times)
    total = len(times) * sum(len(p.points) for r in rigs for p in r.prims)
    done = 0
    with captured_diagnostics():
        for rig in rigs:
            local = _locals_from_usdskel(rig, times) if method == "source" else _locals_from_tracks(rig, joints, len(times))
            matrices = skel_space(rig, local) @ np.linalg.inv(rig.bind)
            for prim in rig.prims:
                if prim.normals_skipped:
                    warn(f"{prim.normals_skipped} are not deformed (only vertex and faceVarying normals are)",
                         file=file, track=prim.path)
                kind = prim.skinning if skinning == "source" else skinning
                rest = prim.points @ prim.geom_bind[:3, :3].T + prim.geom_bind[:3, 3]
                skel_pts = _BLEND[kind](rest, prim.joint_indices, prim.weights, matrices, block=block)
                bake.skinning[prim.path] = kind
                done += len(times) * len(prim.points)
                if progress is not None:
                    progress(done, total)
                if prim.rigid:  # the skinned frame is the new transform, in the parent's space
                    frame = np.zeros((len(times), 4, 4))
                    frame[:, :3, :3] = np.swapaxes(skel_pts[:, 1:] - skel_pts[:, :1], 1, 2)
                    frame[:, :3, 3] = skel_pts[:, 0]
                    frame[:, 3, 3] = 1.0
                    bake.transforms[prim.path] = gprim_from_skel(stage, rig.skeleton, prim.path, times,
                                                                 parent=True) @ frame
                    continue
                to_gprim = gprim_from_skel(stage, rig.skeleton, prim.path, times)
                bake.points[prim.path] = np.einsum("sij,svj->svi", to_gprim[:, :3, :3], skel_pts) + to_gprim[:, None, :3, 3]
                if prim.normals is not None:
                    bake.normals[prim.path] = _skin_normals(prim, kind, matrices, to_gprim, block)
    bake.roots = sorted({str(_skel_root(stage, p)) for p in (*bake.points, *bake.transforms)} - {"None"})
    return bake


def _skel_root(stage, path: str):
    """The SkelRoot above ``path`` (the prim whose skinning the overlay turns off)."""
    from pxr import UsdSkel

    prim = stage.GetPrimAtPath(path)
    while prim and not prim.IsPseudoRoot():
        if prim.IsA(UsdSkel.Root):
            return prim.GetPath()
        prim = prim.GetParent()
    return None

