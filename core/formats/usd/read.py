"""OpenUSD reader.

Reading
-------
* Every ``UsdGeomXformable`` prim with at least one time-sampled or splined
  xformOp in its ``xformOpOrder`` becomes one track named by its prim path.
  Its key times are the union of its ops' time samples and spline knot times
  in *stage* time (layer offsets and scales applied, which
  ``UsdAttribute.GetTimeSamples`` and ``GetSpline`` already do).  The key
  value is ``GetLocalTransformation(t)`` — so pivots, ``!invert!`` ops,
  ``!resetXformStack!``, value blocks (a blocked op contributes nothing) and
  any op order are honoured — transposed to column-vector form and split
  into T, R, S by :func:`keybake.matrix.trs_from_matrix`.  Each op's values
  are read once per prim, in bulk, and the matrices composed with numpy
  exactly as OpenUSD composes them (:mod:`.stack`, bit for bit); only a stack
  numpy does not compose (an inverted ``transform`` op) asks OpenUSD per key.
  Signs and authored Euler angles come from the values already read.
* Each track's ``origin`` (:mod:`.origin`) is OpenUSD's own evaluation at
  any time: ``--method source`` and the fidelity check use it.  ``source``
  names the rotation ops and, for splines, ``spline OP (N knots)``.
* When the prim's only rotation is one rotate op (``rotateXYZ`` … or
  ``rotateX/Y/Z``) the authored angles and order are kept on the track
  (``euler``, ``euler_order``), provided they compose as T·R·S between keys
  too: only translations and scales uniform in magnitude before the op
  (a mirror ``scale (-1, 1, 1)`` before it flips the sign of the kept
  angles, :func:`.checks.euler_signs`), only translations and scales after
  it, no value block at a key, and they reproduce the decomposed rotation.
* Every ``UsdSkelAnimation`` becomes one track per joint (``name`` = the
  animation's path, ``joint`` = the joint path).
* Refused with FILE and WHERE (prim, op): op types OpenUSD does not know,
  op attributes of the wrong value type (:func:`.checks.vet_ops`), NaN
  samples, projective matrices, singular key matrices.  Warned once each:
  OpenUSD diagnostics (e.g. an ``xformOpOrder`` naming a missing op), with
  the path as the user typed it; animated prims inside instances, which are
  not baked (an instance proxy cannot be overridden).
* ``USDC_USE_PREAD=1`` is set (unless already set) so a ``.usdc`` truncated
  while it is read raises an error instead of SIGBUS.

Quaternions: keybake stores (w, x, y, z); ``Gf.Quat*`` are real-first too,
but numpy views of ``Vt.Quat*Array`` are (x, y, z, w).  Matrices: keybake is
column-vector, ``GfMatrix4d`` is row-vector.
"""
from __future__ import annotations

import fnmatch
import os

import numpy as np

from .diagnostics import captured_diagnostics, clean, forget_warnings, open_stage, warn_once  # first: sets USDC_USE_PREAD
from pxr import Sdf, Tf, Usd, UsdGeom, UsdSkel  # noqa: E402

from ...errors import KeybakeError, warn  # noqa: E402
from ...euler import quat_from_euler  # noqa: E402
from ...model import EULER_ORDERS, Animation, Track  # noqa: E402
from ...quaternion import quat_angle, quat_make_continuous, quat_multiply  # noqa: E402
from .checks import animated_times, euler_signs, local_matrices, vet_ops  # noqa: E402
from .origin import UsdJointOrigin, UsdXformOrigin, clear_stage_cache, local_trs  # noqa: E402
from .plays_as import plays_as_slerp  # noqa: E402
from .stack import local_rows, op_values  # noqa: E402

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


def _authored_euler(op, values, rotation, scale, signs):
    """(euler (n, 3) degrees, order, rotation, scale) of ``op``'s ``values`` (:class:`.stack.OpValues`) if they give the prim's rotation.

    ``signs`` (n, 3) turn the authored angles into the prim's own rotation
    (:func:`euler_signs`).  The decomposition may have put a mirror on
    another axis than the file did (``R·diag(s)`` is also ``(R·H)·diag(F·s)``
    for a half turn H flipping two axes F); rotation and scale are then
    re-expressed so that they agree with the angles.  (None, None, rotation,
    scale) when the angles do not reproduce the rotation.
    """
    order = _ROTATE_ORDERS[_op_type(op)]
    values = values.values
    if order in AXIS_SLOT:
        euler = np.zeros((len(values), 3))
        euler[:, AXIS_SLOT[order]] = values.reshape(-1)
    else:
        euler = values.reshape(-1, 3)
    euler = euler * signs + 0.0  # + 0.0: no -0 angles
    want = quat_from_euler(euler, order)
    best_r, best_s = rotation.copy(), scale.copy()
    best = quat_angle(want, rotation)
    for axis in range(3):
        half = np.zeros(4)
        half[1 + axis] = 1.0
        r = quat_multiply(rotation, half)
        flip = -np.ones(3)
        flip[axis] = 1.0
        angle = quat_angle(want, r)
        better = angle < best
        best = np.where(better, angle, best)
        best_r[better], best_s[better] = r[better], (scale * flip)[better]
    if np.max(best) > _EULER_AGREE:
        return None, None, rotation, scale
    return euler, order, quat_make_continuous(best_r), best_s


def _orient_values(ops, values: dict, times, file: str, path: str) -> dict:
    """{op name: (n, 4) w-first values or None if blocked at a key} of the orient ops, from ``values``.

    A NaN or Inf is refused here, as one in any other op is: OpenUSD
    turns a NaN orient quaternion into identity, while in the other ops a
    NaN reaches the local matrix, which :func:`local_trs` refuses.
    """
    out = {}
    for op in ops:
        if _op_type(op) != "orient":
            continue
        got = values[op.GetOpName()]
        out[op.GetOpName()] = got.values if got.present.all() else None
        bad = got.present & ~np.isfinite(got.values).all(axis=1)
        if bad.any():
            raise KeybakeError(f"{op.GetOpName()}: expected finite numbers, got NaN or Inf",
                               file=file, track=path, time=float(times[int(np.flatnonzero(bad)[0])]))
    return out


def _authored_signs(ops, orient: dict, rotation) -> np.ndarray:
    """``rotation`` with the signs of a lone ``orient`` op's authored quaternions.

    The decomposed matrices lose the sign; keeping the authored one lets
    ``inspect`` report sign flips in the source.  Unchanged when the orient op
    is not the prim's only rotation, is blocked at a key, or does not
    reproduce it.
    """
    rot = [op for op in ops if _op_type(op) in _ROTATION_OPS]
    if len(rot) != 1 or _op_type(rot[0]) != "orient" or rot[0].IsInverseOp():
        return rotation
    authored = orient.get(rot[0].GetOpName())
    if authored is None or authored.shape != rotation.shape or np.max(quat_angle(authored, rotation)) > _EULER_AGREE:
        return rotation
    return np.where(np.sum(authored * rotation, axis=1, keepdims=True) < 0, -rotation, rotation)


def _source_text(ops, splines) -> str:
    rot_names = [op.GetOpName() for op in ops if _op_type(op) in _ROTATION_OPS]
    text = "usd:" + (",".join(rot_names) if rot_names else "xformOp")
    if splines:
        text += " spline " + ",".join(f"{name} ({count} knots)" for name, count in splines)
    return text


def _xform_track(prim, file: str, parent: str | None, source) -> Track | None:
    """The track of one xformable prim, or None when nothing is time-sampled or splined."""
    path = str(prim.GetPath())
    vet_ops(prim, file=file)
    xf = UsdGeom.Xformable(prim)
    ops = xf.GetOrderedXformOps()
    times, splines = animated_times(ops)
    if not times.size:
        return None
    samples: dict = {}  # each op's layer samples, read once: the origin evaluates from them too
    values = {op.GetOpName(): op_values(op, times, samples) for op in ops}
    orient = _orient_values(ops, values, times, file, path)
    rows = local_rows(ops, values, len(times))  # OpenUSD's matrices, bit for bit, composed with numpy
    if rows is None:  # an op numpy does not compose (an inverted transform): OpenUSD per key
        rows = local_matrices(xf, times.tolist(), file=file, track=path)  # refuses a singular inverted op
    translation, rotation, scale, sheared = local_trs(rows, file=file, track=path, times=times)
    if np.any(sheared):
        first = int(np.flatnonzero(sheared)[0])
        warn(f"shear dropped at {int(sheared.sum())} of {len(times)} keys (the local matrix is not T·R·S)",
             file=file, track=path, time=float(times[first]))
    euler = order = None
    rot_op = _single_rotate_op(ops)
    signs = euler_signs(ops, rot_op, times.tolist(), values=values) if rot_op is not None else None
    if signs is not None:
        euler, order, rotation, scale = _authored_euler(rot_op, values[rot_op.GetOpName()], rotation, scale, signs)
    rotation = _authored_signs(ops, orient, rotation)
    origin = UsdXformOrigin(source[0], path, file, stage=source[1], samples=samples,  # source: (file path, open stage)
                            plays_as="slerp" if plays_as_slerp(ops, samples) else None)
    return Track(name=path, times=times, translation=translation, rotation=rotation, scale=scale,
                 parent=parent, euler=euler, euler_order=order, source=_source_text(ops, splines), origin=origin)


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


def _skel_tracks(prim, file: str, fallback_time: float, source) -> list[Track]:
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
                  rotation=rotation[:, j], scale=scale[:, j], source="usd:SkelAnimation",
                  origin=UsdJointOrigin(source[0], path, joint, j, file, stage=source[1]))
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
    # a stage cached for unpickled origins holds its layers: drop it, or a
    # file changed on disk since would be read as it was
    clear_stage_cache()
    forget_warnings(path)  # reported again by this read, once (the writer's reopening repeats none)
    stage = open_stage(path, file)
    timing = _stage_timing(stage)
    fallback = timing.get("start_time_code", 0.0)
    source_file = os.path.abspath(path)
    try:
        with captured_diagnostics() as messages:
            tracks = _traverse(stage, file, select, fallback, (source_file, stage))
            _warn_instanced(stage, file, select)
    except Tf.CppException as exc:  # e.g. a .usdc truncated while it is read (USDC_USE_PREAD)
        raise KeybakeError(f"OpenUSD could not read the file (changed or truncated while read?): "
                           f"{clean(str(exc).splitlines()[0])}", file=file) from None
    for text in dict.fromkeys(messages):  # once each, with the path as the user typed it
        warn_once(path, file, f"OpenUSD: {text.replace(os.path.abspath(path), file)}")
    return Animation(tracks=tracks, metadata=_stage_metadata(stage), source_path=os.path.abspath(path)
                     if label is None else None, **timing)


def _traverse(stage, file: str, select, fallback: float, source) -> list[Track]:
    """The tracks of the stage's animated xformables and SkelAnimations, parents first."""
    tracks: list[Track] = []
    names: set = set()
    for prim in stage.Traverse():
        prim_path = str(prim.GetPath())
        if not _selected(prim_path, select):
            continue
        if prim.IsA(UsdSkel.Animation):
            tracks.extend(_skel_tracks(prim, file, fallback, source))
        elif prim.IsA(UsdGeom.Xformable):
            track = _xform_track(prim, file, _nearest_track_ancestor(prim_path, names), source)
            if track is not None:
                tracks.append(track)
                names.add(prim_path)
    return tracks


def _is_animated(prim) -> bool:
    if prim.IsA(UsdSkel.Animation):
        return True
    if not prim.IsA(UsdGeom.Xformable):
        return False
    return any(op.GetNumTimeSamples() or op.GetAttr().HasSpline() for op in UsdGeom.Xformable(prim).GetOrderedXformOps())


def _warn_instanced(stage, file: str, select) -> None:
    """One warning per prototype whose animated descendants are not baked (instance proxies can't be overridden)."""
    for proto in stage.GetPrototypes():
        instances = [str(p.GetPath()) for p in proto.GetInstances()]
        inside = [p for p in Usd.PrimRange(proto) if p != proto and _is_animated(p)]
        if not instances or not inside:
            continue
        example = instances[0] + str(inside[0].GetPath())[len(str(proto.GetPath())):]
        if select and not any(_selected(i + str(p.GetPath())[len(str(proto.GetPath())):], select)
                              for i in instances for p in inside):
            continue
        warn(f"{len(inside)} animated prim(s) inside {len(instances)} instance(s) are not baked (e.g. {example}): "
             f"an instance proxy cannot be overridden; bake the prim the instances reference, or make "
             f"{instances[0]} not instanceable", file=file, where=instances[0])
