"""OpenUSD reader and writer (SPEC §4 and §7).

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

Writing
-------
The layer is generated as ``.usda`` text straight from numpy (``repr`` of
doubles round-trips exactly), which is several times faster than authoring
samples through the Sdf API; ``.usdc`` output imports that text into an
anonymous layer and exports it as crate.  See ``docs/usd.md`` for layouts,
op choices and precision.

Quaternions: keybake stores (w, x, y, z); ``Gf.Quat*`` and ``.usda`` text
are real-first too, but numpy views of ``Vt.Quat*Array`` are (x, y, z, w).
Matrices: keybake is column-vector, ``GfMatrix4d`` is row-vector.
"""
from __future__ import annotations

import contextlib
import fnmatch
import os
import re

import numpy as np

# OpenUSD memory-maps .usdc files; one truncated while it is read would kill
# the process with SIGBUS.  With pread it raises an error we report instead.
# (Read by OpenUSD when it first opens a crate file, so setting it here, before
# any stage is opened, is enough; a value the user set is kept.)
os.environ.setdefault("USDC_USE_PREAD", "1")

from pxr import Pcp, Sdf, Tf, Usd, UsdGeom, UsdSkel, UsdUtils  # noqa: E402

from ..errors import KeybakeError, warn
from ..euler import euler_from_quat, quat_from_euler
from ..matrix import matrix_from_trs, trs_from_matrix
from ..model import EULER_ORDERS, Animation, Track
from ..quaternion import quat_angle, quat_make_continuous, quat_multiply
from . import USD_EXTENSIONS, Format, register, usda_text
from .usd_checks import animated_times, euler_signs, vet_ops
from .usd_origin import UsdJointOrigin, UsdXformOrigin, clear_stage_cache, local_trs, remember_stage

__all__ = ["read_usd", "write_usd", "validation_errors", "USD_LAYOUTS", "USD_OPS", "PRECISIONS"]

USD_LAYOUTS = ("overlay", "flatten", "delta")
USD_OPS = ("trs", "matrix", "euler")
PRECISIONS = ("double", "float")

#: Op type name -> Euler order for the rotate ops whose angles we keep.
_ROTATE_ORDERS = {f"rotate{o}": o for o in EULER_ORDERS + ("X", "Y", "Z")}
_ROTATION_OPS = set(_ROTATE_ORDERS) | {"orient", "transform"}
_AXIS_SLOT = {"X": 0, "Y": 1, "Z": 2}
#: Authored Euler angles are kept only if they give the decomposed rotation
#: to within this angle (radians); float angles agree to ~1e-12.
_EULER_AGREE = 1e-7
#: Skel quaternions farther than this from unit length are reported.
_UNIT_TOL = 1e-5
#: Suffix for our ops where the source has an attribute of the same name and
#: another type (USD would warn about, and validators flag, the mismatch).
OP_SUFFIX = "keybake"


# --------------------------------------------------------------------------
# diagnostics
# --------------------------------------------------------------------------

_PXR_NOISE = re.compile(r"pxrInternal_v\d+_\d+__pxrReserved__(::|_)")
# The text parser names the PEGTL grammar rule it was matching; users need the place only.
_PARSE_RULE = re.compile(r"parse error matching .*? at '", flags=re.S)


def _clean(text: str) -> str:
    return _PARSE_RULE.sub("parse error at '", _PXR_NOISE.sub("", str(text))).strip()


def _tf_messages(exc: Exception) -> str:
    """The human part of a ``Tf.ErrorException``: each error's quoted text."""
    parts = re.findall(r" : '(.*?)'(?=\n\tError in |$)", str(exc), flags=re.S)
    return "; ".join(_clean(p) for p in parts) or _clean(exc) or type(exc).__name__


@contextlib.contextmanager
def _captured_diagnostics():
    """Collect pxr warnings/statuses instead of letting them print to stderr.

    Yields a list that is filled with the cleaned commentaries on exit.
    """
    delegate = UsdUtils.CoalescingDiagnosticDelegate()
    messages: list[str] = []
    try:
        yield messages
    finally:
        messages.extend(_clean(d.commentary) for d in delegate.TakeUncoalescedDiagnostics())
        del delegate


# --------------------------------------------------------------------------
# reading
# --------------------------------------------------------------------------

def _open_stage(path: str, file: str) -> Usd.Stage:
    """Open ``path`` fully loaded; refuse unreadable files and missing sublayers."""
    with _captured_diagnostics() as messages:
        try:
            stage = Usd.Stage.Open(path, Usd.Stage.LoadAll)
        except Tf.ErrorException as exc:
            raise KeybakeError(f"expected a USD file OpenUSD can open, got: {_tf_messages(exc)}", file=file) from None
    if stage is None:
        raise KeybakeError("expected a USD file OpenUSD can open, got one it refused", file=file)
    for err in stage.GetCompositionErrors():
        text = _clean(err).replace(path, file)
        if isinstance(err, Pcp.ErrorInvalidSublayerPath):
            raise KeybakeError(f"expected every sublayer to open, got: {text}", file=file)
        warn(f"OpenUSD composition error: {text}", file=file)
    for text in dict.fromkeys(messages):  # keep order, drop repeats
        if "sublayer" not in text:
            warn(f"OpenUSD: {text}", file=file)
    return stage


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


def _authored_euler(op, times, rotation, scale, signs):
    """(euler (n, 3) degrees, order, rotation, scale) of ``op`` at ``times`` if they give the prim's rotation.

    ``signs`` (n, 3) turn the authored angles into the prim's own rotation
    (:func:`euler_signs`).  The decomposition may have put a mirror on
    another axis than the file did (``R·diag(s)`` is also ``(R·H)·diag(F·s)``
    for a half turn H flipping two axes F); rotation and scale are then
    re-expressed so that they agree with the angles.  (None, None, rotation,
    scale) when the angles do not reproduce the rotation.
    """
    order = _ROTATE_ORDERS[_op_type(op)]
    values = np.array([op.Get(t) for t in times], dtype=np.float64)
    if order in _AXIS_SLOT:
        euler = np.zeros((len(times), 3))
        euler[:, _AXIS_SLOT[order]] = values.reshape(-1)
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


def _authored_signs(ops, times, rotation) -> np.ndarray:
    """``rotation`` with the signs of a lone ``orient`` op's authored quaternions.

    The decomposed matrices lose the sign; keeping the authored one lets
    ``inspect`` report sign flips in the source.  Unchanged when the orient op
    is not the prim's only rotation, is blocked at a key, or does not
    reproduce it.
    """
    rot = [op for op in ops if _op_type(op) in _ROTATION_OPS]
    if len(rot) != 1 or _op_type(rot[0]) != "orient" or rot[0].IsInverseOp():
        return rotation
    values = [rot[0].Get(t) for t in times]
    if any(q is None for q in values):
        return rotation
    authored = np.array([[q.GetReal(), *q.GetImaginary()] for q in values], dtype=np.float64)
    if authored.shape != rotation.shape or np.max(quat_angle(authored, rotation)) > _EULER_AGREE:
        return rotation
    return np.where(np.sum(authored * rotation, axis=1, keepdims=True) < 0, -rotation, rotation)


def _refuse_nan_samples(ops, file: str, path: str) -> None:
    """A NaN or Inf in any op's authored samples is refused (OpenUSD would turn a NaN orient into identity)."""
    for op in ops:
        attr = op.GetAttr()
        for t in attr.GetTimeSamples():
            value = attr.Get(t)
            if value is None:  # a value block
                continue
            if not np.all(np.isfinite(np.asarray(_plain(value), dtype=np.float64))):
                raise KeybakeError(f"{op.GetOpName()}: expected finite numbers, got NaN or Inf",
                                   file=file, track=path, time=float(t))


def _plain(value):
    """Numbers of a Gf value (quaternions as w, x, y, z)."""
    if hasattr(value, "GetReal"):
        return [value.GetReal(), *value.GetImaginary()]
    return value


def _source_text(ops, splines) -> str:
    rot_names = [op.GetOpName() for op in ops if _op_type(op) in _ROTATION_OPS]
    text = "usd:" + (",".join(rot_names) if rot_names else "xformOp")
    if splines:
        text += " spline " + ",".join(f"{name} ({count} knots)" for name, count in splines)
    return text


def _xform_track(prim, file: str, parent: str | None, source_file: str | None) -> Track | None:
    """The track of one xformable prim, or None when nothing is time-sampled or splined."""
    path = str(prim.GetPath())
    vet_ops(prim, file=file)
    xf = UsdGeom.Xformable(prim)
    ops = xf.GetOrderedXformOps()
    times, splines = animated_times(ops)
    if not times.size:
        return None
    _refuse_nan_samples(ops, file, path)
    # One C++ evaluation per key is unavoidable; everything after is one
    # vectorised decomposition for the whole prim.
    rows = np.array([xf.GetLocalTransformation(Usd.TimeCode(t)) for t in times.tolist()])
    translation, rotation, scale, sheared = local_trs(rows, file=file, track=path, times=times)
    if np.any(sheared):
        first = int(np.flatnonzero(sheared)[0])
        warn(f"shear dropped at {int(sheared.sum())} of {len(times)} keys (the local matrix is not T·R·S)",
             file=file, where=f"{path} t={times[first]:g}")
    euler = order = None
    rot_op = _single_rotate_op(ops)
    signs = euler_signs(ops, rot_op, times.tolist()) if rot_op is not None else None
    if signs is not None:
        euler, order, rotation, scale = _authored_euler(rot_op, times.tolist(), rotation, scale, signs)
    rotation = _authored_signs(ops, times.tolist(), rotation)
    origin = UsdXformOrigin(source_file, path, file) if source_file else None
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
            raise KeybakeError(f"{name}: expected {len(joints)} elements (one per joint), got {len(arr)}",
                               file=file, where=f"{path} {name} t={t:g}")
        out[i] = arr
    return out


def _skel_tracks(prim, file: str, fallback_time: float, source_file: str | None) -> list[Track]:
    """One track per joint of a UsdSkelAnimation."""
    anim = UsdSkel.Animation(prim)
    path = str(prim.GetPath())
    joints = [str(j) for j in (anim.GetJointsAttr().Get() or [])]
    if not joints:
        warn("SkelAnimation has no joints; skipped", file=file, where=path)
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
        raise KeybakeError("rotations: expected non-zero quaternions, got one of zero length",
                           file=file, where=f"{path} rotations[{j}] t={times[i]:g}")
    if np.any(np.abs(norm - 1) > _UNIT_TOL):
        i, j = np.argwhere(np.abs(norm - 1) > _UNIT_TOL)[0]
        warn(f"non-unit quaternion normalised (length {norm[i, j]:.6g})", file=file,
             where=f"{path} rotations[{j}] t={times[i]:g}")
    rotation = rotation / norm[..., None]
    origin = (lambda j, joint: UsdJointOrigin(source_file, path, joint, j, file)) if source_file else (lambda j, joint: None)  # noqa: E731
    return [Track(name=path, joint=joint, times=times, translation=translation[:, j],
                  rotation=rotation[:, j], scale=scale[:, j], source="usd:SkelAnimation", origin=origin(j, joint))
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
    # a stage kept from an earlier read holds its layers: drop it, or a file
    # changed on disk since would be read as it was
    clear_stage_cache()
    stage = _open_stage(path, file)
    timing = _stage_timing(stage)
    fallback = timing.get("start_time_code", 0.0)
    source_file = remember_stage(path, stage)
    try:
        with _captured_diagnostics() as messages:
            tracks = _traverse(stage, file, select, fallback, source_file)
            _warn_instanced(stage, file, select)
    except Tf.CppException as exc:  # e.g. a .usdc truncated while it is read (USDC_USE_PREAD)
        raise KeybakeError(f"OpenUSD could not read the file (changed or truncated while read?): "
                           f"{_clean(str(exc).splitlines()[0])}", file=file) from None
    for text in dict.fromkeys(messages):  # once each, with the path as the user typed it
        warn(f"OpenUSD: {text.replace(os.path.abspath(path), file)}", file=file)
    return Animation(tracks=tracks, metadata=_stage_metadata(stage), source_path=os.path.abspath(path)
                     if label is None else None, **timing)


def _traverse(stage, file: str, select, fallback: float, source_file: str) -> list[Track]:
    """The tracks of the stage's animated xformables and SkelAnimations, parents first."""
    tracks: list[Track] = []
    names: set = set()
    for prim in stage.Traverse():
        prim_path = str(prim.GetPath())
        if not _selected(prim_path, select):
            continue
        if prim.IsA(UsdSkel.Animation):
            tracks.extend(_skel_tracks(prim, file, fallback, source_file))
        elif prim.IsA(UsdGeom.Xformable):
            track = _xform_track(prim, file, _nearest_track_ancestor(prim_path, names), source_file)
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


# --------------------------------------------------------------------------
# writing: number and value text
# --------------------------------------------------------------------------

def _fmt_double(values) -> list:
    """Shortest round-trip decimal text of each float64 (``repr``)."""
    return list(map(float.__repr__, np.ascontiguousarray(values, dtype=np.float64).ravel().tolist()))


def _fmt_float(values) -> list:
    """Text of each value rounded to float32 (9 significant digits round-trip a float32)."""
    f32 = np.ascontiguousarray(values, dtype=np.float32).ravel().tolist()
    return list(map("{:.9g}".format, f32))


def _fmt_half(values) -> list:
    return list(map(float.__repr__, np.ascontiguousarray(values, dtype=np.float16).astype(np.float64).ravel().tolist()))


def _time_samples(type_name: str, name: str, times, values, fmt, shape: tuple, indent: str) -> str:
    """``type name.timeSamples = { t: value, ... }`` for values shaped (n, *shape).

    ``shape`` () is a scalar, (k,) a tuple, (r, c) a matrix, ("array", J, k)
    an array of J tuples.
    """
    n = len(times)
    if fmt is _fmt_double and len(shape) <= 1:  # the common case, formatted in bulk (usda_text)
        vals = np.asarray(values, dtype=np.float64)
        return usda_text.time_samples(type_name, name, times, vals.reshape(n, -1) if shape else vals.reshape(n), indent)
    cells = fmt(values)
    k = len(cells) // n if n else 0
    if shape == ():
        value = "{}"
    elif len(shape) == 1:
        value = "(" + ", ".join(["{}"] * shape[0]) + ")"
    elif shape[0] == "array":
        value = "[" + ", ".join(["(" + ", ".join(["{}"] * shape[2]) + ")"] * shape[1]) + "]"
    else:
        row = "(" + ", ".join(["{}"] * shape[1]) + ")"
        value = "(" + ", ".join([row] * shape[0]) + ")"
    line = indent + "    {}: " + value + ","
    columns = [cells[j::k] for j in range(k)]
    body = "\n".join(map(line.format, _fmt_double(times), *columns))
    return f"{indent}{type_name} {name}.timeSamples = {{\n{body}\n{indent}}}\n"


# --------------------------------------------------------------------------
# writing: prim content
# --------------------------------------------------------------------------

_TYPES = {
    "double": dict(vec="double3", quat="quatd", scalar="double", fmt=_fmt_double),
    "float": dict(vec="float3", quat="quatf", scalar="float", fmt=_fmt_float),
}


def _op_name(base: str, type_name: str, src_prim) -> str:
    """``base``, or ``base:keybake`` if the source already has ``base`` with another type."""
    if src_prim is not None:
        attr = src_prim.GetAttribute(base)
        if attr and attr.GetTypeName() and str(attr.GetTypeName()) != type_name:
            return f"{base}:{OP_SUFFIX}"
    return base


def _euler_angles(track: Track):
    """(degrees (n, 3), order) for ``--usd-ops euler``: authored angles if any, else derived and unwrapped."""
    if track.euler is not None:
        return np.asarray(track.euler), track.euler_order
    deg = euler_from_quat(track.rotation, "XYZ")
    return np.unwrap(deg, period=360.0, axis=0), "XYZ"


def _xform_body(track: Track, ops: str, precision: str, src_prim, indent: str) -> str:
    """Time-sampled ops plus a fresh ``xformOpOrder`` for one prim track."""
    ty = _TYPES[precision]
    fmt, times = ty["fmt"], track.times
    parts, order = [], []

    def add(base, type_name, values, shape, fmt=fmt):
        name = _op_name(base, type_name, src_prim)
        parts.append(_time_samples(type_name, name, times, values, fmt, shape, indent))
        order.append(name)

    if ops == "matrix":
        m = matrix_from_trs(track.translation, track.rotation, track.scale)
        add("xformOp:transform", "matrix4d", np.swapaxes(m, 1, 2), (4, 4), _fmt_double)  # row-vector
    else:
        add("xformOp:translate", ty["vec"], track.translation, (3,))
        if ops == "trs":
            add("xformOp:orient", ty["quat"], track.rotation, (4,))
        else:
            deg, eorder = _euler_angles(track)
            if eorder in _AXIS_SLOT:
                add(f"xformOp:rotate{eorder}", ty["scalar"], deg[:, _AXIS_SLOT[eorder]], ())
            else:
                add(f"xformOp:rotate{eorder}", ty["vec"], deg, (3,))
        add("xformOp:scale", ty["vec"], track.scale, (3,))
    if src_prim is not None and UsdGeom.Xformable(src_prim) and UsdGeom.Xformable(src_prim).GetResetXformStack():
        order.insert(0, "!resetXformStack!")  # keep the source's decision to ignore the parent
    op_list = ", ".join(f'"{n}"' for n in order)
    parts.append(f"{indent}uniform token[] xformOpOrder = [{op_list}]\n")
    return "".join(parts)


def _skel_body(tracks: list, src_prim, indent: str, label: str) -> str:
    """Time-sampled ``translations`` / ``rotations`` / ``scales`` for one SkelAnimation."""
    joints = [t.joint for t in tracks]
    if src_prim is not None:
        src_joints = [str(j) for j in (UsdSkel.Animation(src_prim).GetJointsAttr().Get() or [])]
        if set(src_joints) == set(joints):
            by_joint = {t.joint: t for t in tracks}
            tracks = [by_joint[j] for j in src_joints]
            joints = src_joints
    times = tracks[0].times
    for t in tracks[1:]:
        if t.times.shape != times.shape or np.any(t.times != times):
            raise KeybakeError("expected every joint of a SkelAnimation to share key times, got different ones "
                               "(resample the animation first)", where=t.label)
    tr = np.stack([t.translation for t in tracks], axis=1)
    q = np.stack([t.rotation for t in tracks], axis=1)  # (n, J, 4) w first, as usda text wants
    sc = np.stack([t.scale for t in tracks], axis=1)
    j = len(joints)
    joint_list = ", ".join(f'"{name}"' for name in joints)
    return "".join([
        f"{indent}uniform token[] joints = [{joint_list}]\n",
        _time_samples("float3[]", "translations", times, tr, _fmt_float, ("array", j, 3), indent),
        _time_samples("quatf[]", "rotations", times, q, _fmt_float, ("array", j, 4), indent),
        _time_samples("half3[]", "scales", times, sc, _fmt_half, ("array", j, 3), indent),
    ])


# --------------------------------------------------------------------------
# writing: layer assembly
# --------------------------------------------------------------------------

def _check_prim_path(track: Track) -> Sdf.Path:
    if not Sdf.Path.IsValidPathString(track.name):
        raise KeybakeError(f"expected a USD prim path like /World/Arm as the track name, got {track.name!r}",
                           where=track.label)
    p = Sdf.Path(track.name)
    if not (p.IsAbsolutePath() and p.IsPrimPath()) or p == Sdf.Path.absoluteRootPath:
        raise KeybakeError(f"expected an absolute USD prim path like /World/Arm as the track name, got {track.name!r}",
                           where=track.label)
    return p


class _Node:
    __slots__ = ("name", "children", "body", "kind")

    def __init__(self, name):
        self.name, self.children, self.body, self.kind = name, {}, "", "Xform"


def _tree(entries) -> _Node:
    """Prim hierarchy of ``(Sdf.Path, body text, typeName)`` entries."""
    root = _Node("")
    for path, body, kind in entries:
        node = root
        for name in path.pathString.strip("/").split("/"):
            node = node.children.setdefault(name, _Node(name))
        node.body, node.kind = body, kind
    return root


def _emit(node: _Node, prefix: str, src, layout: str, depth: int, out: list) -> None:
    """Append the text of ``node``'s children (``over`` where the source has the prim, else ``def``)."""
    indent = "    " * depth
    for name, child in node.children.items():
        path = f"{prefix}/{name}"
        exists = src is not None and src.GetPrimAtPath(path).IsValid()
        head = f'over "{name}"' if layout == "delta" or exists else f'def {child.kind} "{name}"'
        out.append(f"{indent}{head}\n{indent}{{\n")
        out.append(child.body.replace("\0", "    " * (depth + 1)))
        _emit(child, path, src, layout, depth + 1, out)
        out.append(f"{indent}}}\n")


def _header(animation: Animation, sublayer: str | None, default_prim: str | None) -> str:
    start, end = animation.start_time_code, animation.end_time_code
    if start is None or end is None:
        lo, hi = animation.key_time_range()
        start = lo if start is None else start
        end = hi if end is None else end
    meta = {}
    if default_prim:
        meta["defaultPrim"] = f'"{default_prim}"'
    meta["doc"] = '"Baked by keybake"'
    meta["endTimeCode"] = repr(float(end))
    meta["framesPerSecond"] = repr(float(animation.frames_per_second))
    # Always authored (USD's fallbacks when unknown, which mean the same):
    # validators reject a stage that leaves them implicit.
    meta["metersPerUnit"] = repr(float(animation.metadata.get("metersPerUnit", UsdGeom.LinearUnits.centimeters)))
    meta["startTimeCode"] = repr(float(start))
    if sublayer is not None:
        meta["subLayers"] = f"[\n        @{sublayer}@\n    ]"
    meta["timeCodesPerSecond"] = repr(float(animation.time_codes_per_second))
    up = str(animation.metadata.get("upAxis", UsdGeom.GetFallbackUpAxis()))
    if up not in ("Y", "Z"):
        raise KeybakeError(f"upAxis: expected Y or Z, got {up!r}")
    meta["upAxis"] = f'"{up}"'
    lines = "".join(f"    {k} = {v}\n" for k, v in meta.items())
    return f"#usda 1.0\n(\n{lines})\n\n"


def _source_stage(animation: Animation):
    """The composed input stage when the animation came from a USD file, else None."""
    src = animation.source_path
    if not src or os.path.splitext(str(src))[1].lower() not in USD_EXTENSIONS or not os.path.exists(src):
        return None
    return _open_stage(str(src), str(src))


def _layer_text(animation: Animation, src, layout: str, ops: str, precision: str, sublayer: str | None) -> str:
    entries, skel = [], {}
    for track in animation.tracks:
        path = _check_prim_path(track)
        if track.joint is not None:
            skel.setdefault(path, []).append(track)
            continue
        src_prim = src.GetPrimAtPath(path) if src is not None else None
        src_prim = src_prim if src_prim and src_prim.IsValid() else None
        # "\0" stands for the prim's indentation, known only when the tree is emitted.
        entries.append((path, _xform_body(track, ops, precision, src_prim, "\0"), "Xform"))
    for path, tracks in skel.items():
        src_prim = src.GetPrimAtPath(path) if src is not None else None
        src_prim = src_prim if src_prim and src_prim.IsValid() else None
        entries.append((path, _skel_body(tracks, src_prim, "\0", str(path)), "SkelAnimation"))
    root = _tree(entries)
    default_prim = None
    if src is not None and src.GetRootLayer().defaultPrim:
        default_prim = src.GetRootLayer().defaultPrim
    elif root.children and layout != "delta":
        default_prim = next(iter(root.children))
    out = [_header(animation, sublayer, default_prim)]
    _emit(root, "", src, layout, 0, out)
    return "".join(out)


def _asset_path(target: str, folder: str) -> str:
    rel = os.path.relpath(os.path.abspath(target), os.path.abspath(folder)).replace(os.sep, "/")
    if "@" in rel:
        raise KeybakeError(f"expected a sublayer path without '@', got {rel!r}")
    return rel if rel.startswith(".") else "./" + rel


def _import_text(text: str, file: str) -> Sdf.Layer:
    layer = Sdf.Layer.CreateAnonymous(".usda")
    with _captured_diagnostics():
        try:
            ok = layer.ImportFromString(text)
        except Tf.ErrorException as exc:  # pragma: no cover - our own text should always parse
            raise KeybakeError(f"internal error: generated USD text did not parse: {_tf_messages(exc)}", file=file) from None
    if not ok:  # pragma: no cover
        raise KeybakeError("internal error: generated USD text did not parse", file=file)
    return layer


def write_usd(animation: Animation, tmp_path, *, final_path, usd_layout: str = "overlay", usd_ops: str = "trs",
              precision: str = "double", **ignored) -> None:
    """Write baked tracks as a USD layer.

    Parameters
    ----------
    animation : Animation
    tmp_path : str
        Where to write (same extension as ``final_path``; renamed later).
    final_path : str
        The eventual output; an overlay's sublayer path is relative to its folder.
    usd_layout : {"overlay", "flatten", "delta"}
        ``overlay`` sublayers ``animation.source_path`` and authors ``over``
        specs; ``flatten`` composes that and flattens it into one layer;
        ``delta`` writes the overs and metadata only.  Without a USD source,
        overlay and flatten author ``def Xform`` prims (no sublayer).
    usd_ops : {"trs", "matrix", "euler"}
    precision : {"double", "float"}
        Value type of translate / orient / rotate / scale ops (a
        ``transform`` is always ``matrix4d``; SkelAnimation arrays always use
        the schema's float3 / quatf / half3).
    """
    file = str(final_path)
    for value, allowed, flag in ((usd_layout, USD_LAYOUTS, "usd-layout"), (usd_ops, USD_OPS, "usd-ops"),
                                 (precision, PRECISIONS, "precision")):
        if value not in allowed:
            raise KeybakeError(f"--{flag}: expected one of {', '.join(allowed)}, got {value!r}")
    ext = os.path.splitext(str(tmp_path))[1].lower()
    if ext not in (".usda", ".usdc", ".usd"):
        raise KeybakeError(f"cannot write {ext or 'files without an extension'}; expected .usda, .usdc or .usd "
                           "(.usdz is read-only)", file=file)
    src = _source_stage(animation)  # delta uses it too: op types, resetXformStack, joint order
    if src is not None and usd_layout == "overlay":
        if os.path.realpath(file) == os.path.realpath(animation.source_path):
            raise KeybakeError("the output is the input: an overlay would sublayer itself; expected another "
                               "output path (or --usd-layout flatten to replace the input)", file=file)
        sublayer = _asset_path(animation.source_path, os.path.dirname(os.path.abspath(file)))
    elif src is not None and usd_layout == "flatten":
        sublayer = os.path.abspath(animation.source_path).replace(os.sep, "/")
    else:
        sublayer = None
    text = _layer_text(animation, src, usd_layout, usd_ops, precision, sublayer)
    if usd_layout == "flatten" and src is not None:
        layer = _import_text(text, file)
        with _captured_diagnostics():
            flat = Usd.Stage.Open(layer).Flatten()
        _export(flat, str(tmp_path), file)
    elif ext == ".usda":
        with open(tmp_path, "w", encoding="utf-8") as f:
            f.write(text)
    else:
        _export(_import_text(text, file), str(tmp_path), file)


def _export(layer: Sdf.Layer, path: str, file: str) -> None:
    with _captured_diagnostics():
        try:
            ok = layer.Export(path, args={"format": "usdc"} if not path.lower().endswith(".usda") else {})
        except Tf.ErrorException as exc:
            raise KeybakeError(f"could not write the USD layer: {_tf_messages(exc)}", file=file) from None
    if not ok:
        raise KeybakeError("could not write the USD layer", file=file)


def validation_errors(path: str) -> list:
    """OpenUSD validation findings (``[(type, message), ...]``) for the stage at ``path``.

    Uses ``UsdUtils.ComplianceChecker`` where the installed OpenUSD still has
    it, else every registered ``UsdValidation`` validator (26.x replaced the
    checker with that framework).
    """
    checker = getattr(UsdUtils, "ComplianceChecker", None)
    if checker is not None:  # pragma: no cover - older usd-core
        c = checker()
        c.CheckCompliance(str(path))
        return [("Error", e) for e in c.GetErrors()] + [("Failed", e) for e in c.GetFailedChecks()]
    from pxr import UsdValidation
    validators = UsdValidation.ValidationRegistry().GetOrLoadAllValidators()
    stage = Usd.Stage.Open(str(path))
    found = UsdValidation.ValidationContext(validators).Validate(stage)
    return [(str(e.GetType()), e.GetMessage()) for e in found]


register(Format(name="usd", extensions=USD_EXTENSIONS, read=read_usd, write=write_usd, stdio_extension=".usda"))
