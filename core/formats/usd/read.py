"""OpenUSD reader.

Reading
-------
* Every ``UsdGeomXformable`` prim with at least one time-sampled xformOp in
  its ``xformOpOrder`` becomes one track named by its prim path.  Its key
  times are the union of its ops' time samples in *stage* time (layer offsets
  and scales applied, which ``UsdAttribute.GetTimeSamples`` already does).
  The key value is ``GetLocalTransformation(t)`` — so pivots, ``!invert!``
  ops, ``!resetXformStack!`` and any op order are honoured — transposed to
  column-vector form and split into T, R, S by
  :func:`keybake.matrix.trs_from_matrix`.
* When the prim's only rotation is one rotate op (``rotateXYZ`` … or
  ``rotateX/Y/Z``) the authored angles and order are kept on the track
  (``euler``, ``euler_order``), provided they reproduce the decomposed
  rotation (they do not when, e.g., a mirror or an outer non-uniform scale
  changes the rotation part).
* Every ``UsdSkelAnimation`` becomes one track per joint (``name`` = the
  animation's path, ``joint`` = the joint path).

Quaternions: keybake stores (w, x, y, z); ``Gf.Quat*`` are real-first too,
but numpy views of ``Vt.Quat*Array`` are (x, y, z, w).  Matrices: keybake is
column-vector, ``GfMatrix4d`` is row-vector.
"""
from __future__ import annotations

import fnmatch
import os

import numpy as np
from pxr import Sdf, Usd, UsdGeom, UsdSkel

from ...errors import KeybakeError, warn
from ...euler import quat_from_euler
from ...matrix import trs_from_matrix
from ...model import EULER_ORDERS, Animation, Track
from ...quaternion import quat_angle
from .diagnostics import captured_diagnostics, open_stage

__all__ = ["read_usd", "AXIS_SLOT"]

#: Op type name -> Euler order for the rotate ops whose angles we keep.
_ROTATE_ORDERS = {f"rotate{o}": o for o in EULER_ORDERS + ("X", "Y", "Z")}
_ROTATION_OPS = set(_ROTATE_ORDERS) | {"orient", "transform"}
AXIS_SLOT = {"X": 0, "Y": 1, "Z": 2}
#: Authored Euler angles are kept only if they give the decomposed rotation
#: to within this angle (radians); float angles agree to ~1e-12.
_EULER_AGREE = 1e-7
#: Skel quaternions farther than this from unit length are reported.
_UNIT_TOL = 1e-5


def _stage_timing(stage: Usd.Stage) -> dict:
    timing = dict(
        time_codes_per_second=float(stage.GetTimeCodesPerSecond()),
        frames_per_second=float(stage.GetFramesPerSecond()),
    )
    if stage.HasAuthoredMetadata("startTimeCode"):
        timing["start_time_code"] = float(stage.GetStartTimeCode())
    if stage.HasAuthoredMetadata("endTimeCode"):
        timing["end_time_code"] = float(stage.GetEndTimeCode())
    return timing


def _stage_metadata(stage: Usd.Stage) -> dict:
    meta = {}
    if stage.HasAuthoredMetadata("upAxis"):
        meta["upAxis"] = str(UsdGeom.GetStageUpAxis(stage))
    if stage.HasAuthoredMetadata("metersPerUnit"):
        meta["metersPerUnit"] = float(UsdGeom.GetStageMetersPerUnit(stage))
    return meta


def _selected(path: str, select) -> bool:
    return not select or any(fnmatch.fnmatchcase(path, g) for g in select)


def _op_type(op) -> str:
    """The op's type token, e.g. ``"rotateXYZ"`` (suffix and ``!invert!`` excluded)."""
    return str(UsdGeom.XformOp.GetOpTypeToken(op.GetOpType()))


def _single_rotate_op(ops):
    """The one non-inverted rotate op carrying all of a prim's rotation, or None."""
    rot = [op for op in ops if _op_type(op) in _ROTATION_OPS]
    if len(rot) != 1 or _op_type(rot[0]) not in _ROTATE_ORDERS or rot[0].IsInverseOp():
        return None
    return rot[0]


def _authored_euler(op, times, rotation):
    """(euler (n, 3) degrees, order) of ``op`` at ``times`` if it matches ``rotation``."""
    order = _ROTATE_ORDERS[_op_type(op)]
    values = np.array([op.Get(t) for t in times], dtype=np.float64)
    if order in AXIS_SLOT:
        euler = np.zeros((len(times), 3))
        euler[:, AXIS_SLOT[order]] = values.reshape(-1)
    else:
        euler = values.reshape(-1, 3)
    if np.max(quat_angle(quat_from_euler(euler, order), rotation)) > _EULER_AGREE:
        return None, None
    return euler, order


def _authored_signs(ops, times, rotation) -> np.ndarray:
    """``rotation`` with the signs of a lone ``orient`` op's authored quaternions.

    The decomposed matrices lose the sign; keeping the authored one lets
    ``inspect`` report sign flips in the source.  Unchanged when the orient op
    is not the prim's only rotation or does not reproduce it.
    """
    rot = [op for op in ops if _op_type(op) in _ROTATION_OPS]
    if len(rot) != 1 or _op_type(rot[0]) != "orient" or rot[0].IsInverseOp():
        return rotation
    authored = np.array([[q.GetReal(), *q.GetImaginary()] for q in (rot[0].Get(t) for t in times)], dtype=np.float64)
    if authored.shape != rotation.shape or np.max(quat_angle(authored, rotation)) > _EULER_AGREE:
        return rotation
    return np.where(np.sum(authored * rotation, axis=1, keepdims=True) < 0, -rotation, rotation)


def _xform_track(prim, file: str, parent: str | None) -> Track | None:
    """The track of one xformable prim, or None when nothing is time-sampled."""
    xf = UsdGeom.Xformable(prim)
    ops = xf.GetOrderedXformOps()
    samples = [np.asarray(op.GetTimeSamples(), dtype=np.float64) for op in ops]
    if not any(s.size for s in samples):
        return None
    path = str(prim.GetPath())
    times = np.unique(np.concatenate(samples))
    # One C++ evaluation per key is unavoidable; everything after is one
    # vectorised decomposition for the whole prim.
    rows = np.array([xf.GetLocalTransformation(Usd.TimeCode(t)) for t in times.tolist()])
    try:
        translation, rotation, scale, sheared = trs_from_matrix(np.swapaxes(rows, 1, 2))
    except KeybakeError as exc:  # the key index of a prim is its time
        time = None if exc.key is None else float(times[exc.key])
        exc.channel = exc.key = None
        raise exc.with_context(file=file, track=path, time=time)
    if np.any(sheared):
        first = int(np.flatnonzero(sheared)[0])
        warn(f"shear dropped at {int(sheared.sum())} of {len(times)} keys (the local matrix is not T·R·S)",
             file=file, track=path, time=float(times[first]))
    euler = order = None
    rot_op = _single_rotate_op(ops)
    if rot_op is not None:
        euler, order = _authored_euler(rot_op, times.tolist(), rotation)
    rotation = _authored_signs(ops, times.tolist(), rotation)
    rot_names = [op.GetOpName() for op in ops if _op_type(op) in _ROTATION_OPS]
    source = "usd:" + (",".join(rot_names) if rot_names else "xformOp")
    return Track(name=path, times=times, translation=translation, rotation=rotation, scale=scale,
                 parent=parent, euler=euler, euler_order=order, source=source)


def _skel_channel(attr, times, joints, default, width, path, file):
    """Values (n, J, width) of a SkelAnimation array attribute at ``times``."""
    name = attr.GetName()
    if not attr.HasValue():
        return np.broadcast_to(np.asarray(default, dtype=np.float64), (len(times), len(joints), width))
    out = np.empty((len(times), len(joints), width))
    for i, t in enumerate(times):
        value = attr.Get(Usd.TimeCode(t))
        arr = np.asarray(value if value is not None else [], dtype=np.float64).reshape(-1, width)
        if len(arr) != len(joints):
            raise KeybakeError(f"expected {len(joints)} elements (one per joint), got {len(arr)}",
                               file=file, track=path, channel=name, time=float(t))
        out[i] = arr
    return out


def _skel_tracks(prim, file: str, fallback_time: float) -> list[Track]:
    """One track per joint of a UsdSkelAnimation."""
    anim = UsdSkel.Animation(prim)
    path = str(prim.GetPath())
    joints = [str(j) for j in (anim.GetJointsAttr().Get() or [])]
    if not joints:
        warn("SkelAnimation has no joints; skipped", file=file, track=path)
        return []
    attrs = (anim.GetTranslationsAttr(), anim.GetRotationsAttr(), anim.GetScalesAttr())
    times = np.unique(np.concatenate([np.asarray(a.GetTimeSamples(), dtype=np.float64) for a in attrs]))
    if times.size == 0:
        times = np.array([fallback_time])
    tl = times.tolist()
    translation = _skel_channel(attrs[0], tl, joints, (0.0, 0.0, 0.0), 3, path, file)
    xyzw = _skel_channel(attrs[1], tl, joints, (0.0, 0.0, 0.0, 1.0), 4, path, file)
    scale = _skel_channel(attrs[2], tl, joints, (1.0, 1.0, 1.0), 3, path, file)
    rotation = xyzw[..., [3, 0, 1, 2]]  # Vt.QuatfArray numpy view is x, y, z, w
    norm = np.linalg.norm(rotation, axis=-1)
    if np.any(norm <= 0):
        i, j = np.argwhere(norm <= 0)[0]
        raise KeybakeError("expected non-zero quaternions, got one of zero length",
                           file=file, track=path, channel="rotations", key=int(j), time=float(times[i]))
    if np.any(np.abs(norm - 1) > _UNIT_TOL):
        i, j = np.argwhere(np.abs(norm - 1) > _UNIT_TOL)[0]
        warn(f"non-unit quaternion normalised (length {norm[i, j]:.6g})", file=file,
             track=path, channel="rotations", key=int(j), time=float(times[i]))
    rotation = rotation / norm[..., None]
    return [Track(name=path, joint=joint, times=times, translation=translation[:, j],
                  rotation=rotation[:, j], scale=scale[:, j], source="usd:SkelAnimation")
            for j, joint in enumerate(joints)]


def _nearest_track_ancestor(path: str, names: set) -> str | None:
    p = Sdf.Path(path).GetParentPath()
    while p != Sdf.Path.absoluteRootPath and not p.isEmpty:
        if str(p) in names:
            return str(p)
        p = p.GetParentPath()
    return None


def read_usd(path, *, select=None, label=None, **ignored) -> Animation:
    """Read the animated transforms of a USD stage.

    Parameters
    ----------
    path : str
        A ``.usda``, ``.usdc``, ``.usd`` or ``.usdz`` file.
    select : list of str, optional
        ``fnmatch`` globs on prim paths; only matching prims give tracks.
    label : str, optional
        Name for the file in messages (``"-"`` for stdin).

    Returns
    -------
    Animation
        Tracks in stage traversal order (parents before children); ``parent``
        is the nearest ancestor prim that is itself a track.  ``metadata``
        holds ``upAxis`` and ``metersPerUnit`` when authored.

    Raises
    ------
    KeybakeError
        Unreadable file, missing sublayer, singular key matrix, SkelAnimation
        arrays whose length disagrees with ``joints``.
    """
    path = str(path)
    file = label or path
    stage = open_stage(path, file)
    timing = _stage_timing(stage)
    fallback = timing.get("start_time_code", 0.0)
    tracks: list[Track] = []
    names: set = set()
    with captured_diagnostics():
        for prim in stage.Traverse():
            prim_path = str(prim.GetPath())
            if not _selected(prim_path, select):
                continue
            if prim.IsA(UsdSkel.Animation):
                tracks.extend(_skel_tracks(prim, file, fallback))
            elif prim.IsA(UsdGeom.Xformable):
                track = _xform_track(prim, file, _nearest_track_ancestor(prim_path, names))
                if track is not None:
                    tracks.append(track)
                    names.add(prim_path)
    return Animation(tracks=tracks, metadata=_stage_metadata(stage), source_path=os.path.abspath(path)
                     if label is None else None, **timing)
