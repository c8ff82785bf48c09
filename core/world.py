"""World-space transforms: each track composed through every ancestor.

``world(animation, ...)`` bakes the tracks (``keybake.resample``, any
method) and then composes, at every sample time, each track's local
transform with its ancestors' (column-vector)::

    world_j(t) = world_anchor(t) · C_j(t) · local_j(t)

* **JSON** (no USD source): the anchor is ``Track.parent`` and C is the
  identity — parent links only.
* **USD** source: the ancestors of the track's prim are walked up to the
  nearest one that is itself a track (the anchor, already composed with
  keybake's interpolation); the prims in between — animated or not, with
  pivots, ``!invert!`` ops, any op order — contribute their local
  transforms as OpenUSD composes them (``GetLocalTransformation``, once when
  they cannot vary over time, else at each sample).  A prim with
  ``!resetXformStack!`` (the track's own, or one in between) cuts the chain
  there: nothing above it applies, as in USD.

Instancing needs nothing special: tracks are prims of the composed stage,
and an instance's own transform is an ordinary prim's.  SkelAnimation joint
tracks live in joint space (a SkelAnimation can drive several skeletons):
they are returned unchanged, with a warning.
"""
from __future__ import annotations

import os

import numpy as np

from .errors import KeybakeError, warn
from .matrix import matrix_from_trs, trs_from_matrix
from .model import SPACES, Animation, Track
from .resample import resample

__all__ = ["world", "world_matrices", "check_world_output", "usd_stage", "usd_chain", "SPACES"]

#: ``--space`` choices.
_USD_EXTENSIONS = (".usda", ".usdc", ".usd", ".usdz")


def usd_stage(animation: Animation):
    """The composed USD stage ``animation`` was read from, or None.

    None when the source is not a USD file on disk (JSON, glTF, stdin):
    then only the tracks' ``parent`` links are known.

    Returns
    -------
    pxr.Usd.Stage or None
    """
    src = animation.source_path
    if src and os.path.splitext(str(src))[1].lower() in _USD_EXTENSIONS and os.path.exists(src):
        from .formats.usd.diagnostics import open_stage

        return open_stage(str(src), str(src))
    return None


def usd_chain(stage, path: str, names: set, times):
    """What lies between the prim at ``path`` and its nearest ancestor that is a track.

    Parameters
    ----------
    stage : pxr.Usd.Stage
    path : str
        The track's prim path.
    names : set of str
        The prim paths that are tracks (the walk stops at the first one).
    times : ndarray, shape (S,)
        Time codes.

    Returns
    -------
    anchor : str or None
        The ancestor track's prim path; None when the walk reached the root
        or a ``!resetXformStack!``.
    chain : ndarray, shape (S, 4, 4)
        The prims in between composed as OpenUSD composes them
        (column-vector, ``world = world(anchor) · chain · local``); the
        identity when there are none.
    """
    from pxr import Usd, UsdGeom

    prim = stage.GetPrimAtPath(path)
    n = len(times)
    chain = np.broadcast_to(np.eye(4), (n, 4, 4))
    if not prim or (prim.IsA(UsdGeom.Xformable) and UsdGeom.Xformable(prim).GetResetXformStack()):
        return None, chain
    prim = prim.GetParent()
    while prim and not prim.IsPseudoRoot():
        name = str(prim.GetPath())
        if name in names:
            return name, chain
        if prim.IsA(UsdGeom.Xformable):
            xf = UsdGeom.Xformable(prim)
            at = times if xf.TransformMightBeTimeVarying() else times[:1]
            rows = np.array([xf.GetLocalTransformation(Usd.TimeCode(float(t))) for t in at])
            chain = np.broadcast_to(np.swapaxes(rows, 1, 2), (n, 4, 4)) @ chain
            if xf.GetResetXformStack():
                return None, chain
        prim = prim.GetParent()
    return None, chain


def world_matrices(animation: Animation) -> np.ndarray:
    """World matrices (tracks, S, 4, 4), column-vector, of an animation whose tracks share sample times.

    Parameters
    ----------
    animation : Animation
        Already sampled: every track at the same times (as ``resample``
        returns it).  Its ``source_path`` names the USD stage whose
        non-track ancestors are composed.

    Returns
    -------
    ndarray, shape (tracks, S, 4, 4)
        Joint tracks are their local matrices.
    """
    tracks = animation.tracks
    if not tracks:
        return np.zeros((0, 0, 4, 4))
    times = np.asarray(tracks[0].times)
    for t in tracks[1:]:
        if t.times.shape != times.shape or np.any(t.times != times):
            raise KeybakeError("expected every track sampled at the same times (resample first), got different ones",
                               track=t.label)
    stage = usd_stage(animation)
    if stage is None and any(str(t.source).startswith("usd:") for t in tracks):
        warn("the USD source file is not known (stdin?): world transforms compose the parent tracks only, "
             "not the static ancestors between them")
    local = np.stack([matrix_from_trs(t.translation, t.rotation, t.scale) for t in tracks])
    index = {t.name: j for j, t in enumerate(tracks) if t.joint is None}
    out = np.empty_like(local)
    done = np.zeros(len(tracks), bool)

    def compose(j: int) -> None:
        track = tracks[j]
        if track.joint is not None:
            out[j] = local[j]
        elif stage is not None:
            anchor, chain = usd_chain(stage, track.name, set(index), times)
            out[j] = (_world_of(anchor) @ chain if anchor is not None else chain) @ local[j]
        else:
            out[j] = local[j] if track.parent is None else _world_of(track.parent) @ local[j]
        done[j] = True

    def _world_of(name: str) -> np.ndarray:
        k = index.get(name)
        if k is None:
            raise KeybakeError(f"expected the parent track {name!r} in the animation, got none", track=name)
        if not done[k]:
            compose(k)
        return out[k]

    for j in range(len(tracks)):
        if not done[j]:
            compose(j)
    return out


def world(animation: Animation, times=None, *, method="slerp", **options) -> Animation:
    """Bake every track in world space.

    Parameters
    ----------
    animation : Animation
    times : array_like, optional
        Sample times; default the resample defaults (``fps``/``step``/range).
    method : str or Method
        How each track moves between its keys (its ancestors' tracks too).
    **options
        Any other :func:`keybake.resample` parameter (``fps``, ``step``,
        ``start``, ``end``, ``keep_keys``, ``extrapolate``, ``max_samples``).

    Returns
    -------
    Animation
        The same tracks, each one's keys its world transform (T · R · S of
        the world matrix; shear, which a parent's non-uniform scale under a
        rotation can create, is dropped with a warning), with no parents.
    """
    baked = resample(animation, times=times, method=method, **options)
    mats = world_matrices(baked)
    out = []
    joints = [t.label for t in baked.tracks if t.joint is not None]
    if joints:
        warn(f"{len(joints)} SkelAnimation joint track(s) stay in joint space (e.g. {joints[0]})",
             file=animation.source_path, track=joints[0])
    for track, m in zip(baked.tracks, mats):
        if track.joint is not None:
            out.append(track)
            continue
        try:
            t, r, s, sheared = trs_from_matrix(m)
        except KeybakeError as exc:
            time = None if exc.key is None else float(track.times[exc.key])
            exc.channel = exc.key = None
            raise exc.with_context(file=animation.source_path, track=track.label, time=time)
        if np.any(sheared):
            first = int(np.flatnonzero(sheared)[0])
            warn(f"world transform sheared at {int(sheared.sum())} of {len(sheared)} samples (a parent's "
                 "non-uniform scale under a rotation): shear dropped", file=animation.source_path,
                 track=track.label, time=float(track.times[first]))
        out.append(Track(name=track.name, joint=None, times=track.times, translation=t, rotation=r, scale=s,
                         parent=None, source=track.source, baked=True))  # origin: a local evaluation, not this
    return baked.replace(tracks=out, space="world")


def check_world_output(path, format: str | None = None) -> None:
    """Refuse, before the bake, an output format that cannot carry world-space tracks.

    JSON tracks without parents and USD prims under ``!resetXformStack!``
    (:attr:`Animation.space` tells the USD writer) are exact.  A glTF node's
    transform is always relative to its parent node, which the glTF writer
    keeps, so world keys there would compose twice.
    """
    from .formats import format_for

    fmt = format_for(None if str(path) == "-" else str(path), format, role="output")
    if fmt.name == "gltf":
        raise KeybakeError("expected a JSON or USD output for world-space tracks, got glTF (a glTF node's "
                           "transform is relative to its parent node)", file=str(path), param="space")