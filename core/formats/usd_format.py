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
Opinions are authored through the Sdf layer API into an anonymous layer
inside one ``Sdf.ChangeBlock`` — per-attribute Vt arrays built from numpy in
one call, then ``layer.SetTimeSample`` per element (no ``UsdAttribute.Set``,
no per-sample change notices) — and exported as ``.usda`` or crate.  This
measured ~3× faster than generating ``.usda`` text and re-parsing it.  See
``docs/usd.md`` for layouts, op choices and precision.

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
from pxr import Pcp, Sdf, Tf, Usd, UsdGeom, UsdSkel, UsdUtils, Vt

from ..errors import KeybakeError, warn
from ..euler import euler_from_quat, quat_from_euler
from ..matrix import matrix_from_trs, trs_from_matrix
from ..model import EULER_ORDERS, Animation, Track
from ..quaternion import quat_angle, quat_make_continuous
from . import USD_EXTENSIONS, Format, register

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


def _authored_euler(op, times, rotation):
    """(euler (n, 3) degrees, order) of ``op`` at ``times`` if it matches ``rotation``."""
    order = _ROTATE_ORDERS[_op_type(op)]
    values = np.array([op.Get(t) for t in times], dtype=np.float64)
    if order in _AXIS_SLOT:
        euler = np.zeros((len(times), 3))
        euler[:, _AXIS_SLOT[order]] = values.reshape(-1)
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
    except KeybakeError as exc:
        key = re.match(r"key (\d+)", exc.where or "")
        exc.where = f"{path} t={times[int(key.group(1))]:g}" if key else path
        exc.file = file
        raise
    if np.any(sheared):
        first = int(np.flatnonzero(sheared)[0])
        warn(f"shear dropped at {int(sheared.sum())} of {len(times)} keys (the local matrix is not T·R·S)",
             file=file, where=f"{path} t={times[first]:g}")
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
            raise KeybakeError(f"{name}: expected {len(joints)} elements (one per joint), got {len(arr)}",
                               file=file, where=f"{path} {name} t={t:g}")
        out[i] = arr
    return out


def _skel_tracks(prim, file: str, fallback_time: float) -> list[Track]:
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
    stage = _open_stage(path, file)
    timing = _stage_timing(stage)
    fallback = timing.get("start_time_code", 0.0)
    tracks: list[Track] = []
    names: set = set()
    with _captured_diagnostics():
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


# --------------------------------------------------------------------------
# writing: values
# --------------------------------------------------------------------------

_V = Sdf.ValueTypeNames
#: precision -> (vector type, quaternion type, scalar type, Vt vector, Vt quaternion, Vt scalar, numpy dtype)
_TYPES = {
    "double": (_V.Double3, _V.Quatd, _V.Double, Vt.Vec3dArray, Vt.QuatdArray, Vt.DoubleArray, np.float64),
    "float": (_V.Float3, _V.Quatf, _V.Float, Vt.Vec3fArray, Vt.QuatfArray, Vt.FloatArray, np.float32),
}


def _xyzw(q):
    """(…, 4) w-first quaternions as the x, y, z, w memory layout of ``Vt.Quat*Array``."""
    return np.ascontiguousarray(np.asarray(q)[..., [1, 2, 3, 0]])


def _set_samples(layer: Sdf.Layer, prim_spec, name: str, type_name, times: list, values) -> None:
    """Author ``name.timeSamples`` from a Vt array (one element per time).

    ``layer.SetTimeSample`` with elements of a prebuilt Vt array is ~3× faster
    than generating and re-parsing ``.usda`` text; inside the caller's
    ``Sdf.ChangeBlock`` no notices are sent per sample.
    """
    path = Sdf.AttributeSpec(prim_spec, name, type_name).path
    set_sample = layer.SetTimeSample
    for t, v in zip(times, values):
        set_sample(path, t, v)


def _set_uniform_tokens(prim_spec, name: str, tokens: list) -> None:
    spec = Sdf.AttributeSpec(prim_spec, name, _V.TokenArray, Sdf.VariabilityUniform)
    spec.default = Vt.TokenArray(tokens)


def _op_name(base: str, type_name, src_prim) -> str:
    """``base``, or ``base:keybake`` if the source already has ``base`` with another type."""
    if src_prim is not None:
        attr = src_prim.GetAttribute(base)
        if attr and attr.GetTypeName() and attr.GetTypeName() != type_name:
            return f"{base}:{OP_SUFFIX}"
    return base


def _euler_angles(track: Track):
    """(degrees (n, 3), order) for ``--usd-ops euler``: authored angles if any, else derived and unwrapped."""
    if track.euler is not None:
        return np.asarray(track.euler), track.euler_order
    deg = euler_from_quat(track.rotation, "XYZ")
    return np.unwrap(deg, period=360.0, axis=0), "XYZ"


def _write_xform(layer, prim_spec, track: Track, ops: str, precision: str, src_prim) -> None:
    """Time-sampled ops plus a fresh ``xformOpOrder`` (the over's opinion hides the old ops)."""
    vec_t, quat_t, scalar_t, vec_a, quat_a, scalar_a, dtype = _TYPES[precision]
    times = track.times.tolist()
    order = []

    def add(base, type_name, vt_array):
        name = _op_name(base, type_name, src_prim)
        _set_samples(layer, prim_spec, name, type_name, times, vt_array)
        order.append(name)

    if ops == "matrix":
        m = matrix_from_trs(track.translation, track.rotation, track.scale)
        add("xformOp:transform", _V.Matrix4d, Vt.Matrix4dArray.FromNumpy(np.ascontiguousarray(np.swapaxes(m, 1, 2))))
    else:
        add("xformOp:translate", vec_t, vec_a.FromNumpy(np.asarray(track.translation, dtype=dtype)))
        if ops == "trs":
            add("xformOp:orient", quat_t, quat_a.FromNumpy(_xyzw(track.rotation).astype(dtype)))
        else:
            deg, eorder = _euler_angles(track)
            if eorder in _AXIS_SLOT:
                add(f"xformOp:rotate{eorder}", scalar_t, scalar_a.FromNumpy(deg[:, _AXIS_SLOT[eorder]].astype(dtype)))
            else:
                add(f"xformOp:rotate{eorder}", vec_t, vec_a.FromNumpy(np.ascontiguousarray(deg, dtype=dtype)))
        add("xformOp:scale", vec_t, vec_a.FromNumpy(np.asarray(track.scale, dtype=dtype)))
    if src_prim is not None and src_prim.IsA(UsdGeom.Xformable) and UsdGeom.Xformable(src_prim).GetResetXformStack():
        order.insert(0, "!resetXformStack!")  # keep the source's decision to ignore the parent
    _set_uniform_tokens(prim_spec, "xformOpOrder", order)


def _write_skel(layer, prim_spec, tracks: list, src_prim) -> None:
    """Time-sampled ``translations`` / ``rotations`` / ``scales`` of one SkelAnimation (schema types)."""
    joints = [t.joint for t in tracks]
    if src_prim is not None:
        src_joints = [str(j) for j in (UsdSkel.Animation(src_prim).GetJointsAttr().Get() or [])]
        if sorted(src_joints) == sorted(joints):  # keep the source's joint order
            by_joint = {t.joint: t for t in tracks}
            tracks, joints = [by_joint[j] for j in src_joints], src_joints
    times = tracks[0].times
    for t in tracks[1:]:
        if t.times.shape != times.shape or np.any(t.times != times):
            raise KeybakeError("expected every joint of a SkelAnimation to share key times, got different ones "
                               "(resample the animation first)", where=t.label)
    tr = np.stack([t.translation for t in tracks], axis=1).astype(np.float32)  # (n, J, 3)
    q = _xyzw(np.stack([t.rotation for t in tracks], axis=1)).astype(np.float32)
    sc = np.stack([t.scale for t in tracks], axis=1).astype(np.float16)
    tl = times.tolist()
    _set_uniform_tokens(prim_spec, "joints", joints)
    _set_samples(layer, prim_spec, "translations", _V.Float3Array, tl, map(Vt.Vec3fArray.FromNumpy, tr))
    _set_samples(layer, prim_spec, "rotations", _V.QuatfArray, tl, map(Vt.QuatfArray.FromNumpy, q))
    _set_samples(layer, prim_spec, "scales", _V.Half3Array, tl, map(Vt.Vec3hArray.FromNumpy, sc))


# --------------------------------------------------------------------------
# writing: layer assembly
# --------------------------------------------------------------------------

def _check_prim_path(track: Track) -> Sdf.Path:
    p = Sdf.Path(track.name) if Sdf.Path.IsValidPathString(track.name) else None
    if p is None or not (p.IsAbsolutePath() and p.IsPrimPath()) or p == Sdf.Path.absoluteRootPath:
        raise KeybakeError(f"expected an absolute USD prim path like /World/Arm as the track name, got {track.name!r}",
                           where=track.label)
    return p


def _prim_spec(layer, path: Sdf.Path, kind: str, src, layout: str):
    """The prim spec at ``path``: ``over`` where the source has the prim (always in delta), else ``def``.

    Missing ancestors are defined as ``Xform`` so the hierarchy is a valid
    transform hierarchy on its own.
    """
    spec = Sdf.CreatePrimInLayer(layer, path)  # creates ancestors as overs
    if layout == "delta":
        return spec
    node = spec
    while node is not None and node.path != Sdf.Path.absoluteRootPath:
        if (src is None or not src.GetPrimAtPath(node.path).IsValid()) and node.specifier != Sdf.SpecifierDef:
            node.specifier = Sdf.SpecifierDef
            node.typeName = kind if node is spec else "Xform"
        node = node.nameParent
    return spec


def _set_metadata(layer, animation: Animation, sublayer: str | None, default_prim: str | None) -> None:
    start, end = animation.start_time_code, animation.end_time_code
    if start is None or end is None:
        lo, hi = animation.key_time_range()
        start, end = (lo if start is None else start), (hi if end is None else end)
    layer.timeCodesPerSecond = float(animation.time_codes_per_second)
    layer.framesPerSecond = float(animation.frames_per_second)
    layer.startTimeCode, layer.endTimeCode = float(start), float(end)
    layer.documentation = "Baked by keybake"
    if default_prim:
        layer.defaultPrim = default_prim
    if sublayer is not None:
        layer.subLayerPaths.append(sublayer)
    # Always authored (USD's fallbacks when unknown, which mean the same):
    # validators reject a stage that leaves them implicit.
    up = str(animation.metadata.get("upAxis", UsdGeom.GetFallbackUpAxis()))
    if up not in ("Y", "Z"):
        raise KeybakeError(f"upAxis: expected Y or Z, got {up!r}")
    layer.pseudoRoot.SetInfo("upAxis", up)
    layer.pseudoRoot.SetInfo("metersPerUnit", float(animation.metadata.get("metersPerUnit", UsdGeom.LinearUnits.centimeters)))


def _source_stage(animation: Animation):
    """The composed input stage when the animation came from a USD file, else None."""
    src = animation.source_path
    if not src or os.path.splitext(str(src))[1].lower() not in USD_EXTENSIONS or not os.path.exists(src):
        return None
    return _open_stage(str(src), str(src))


def _build_layer(animation: Animation, src, layout: str, ops: str, precision: str, sublayer: str | None) -> Sdf.Layer:
    """An anonymous layer holding the baked opinions and the stage metadata."""
    for track in animation.tracks:
        _check_prim_path(track)
    layer = Sdf.Layer.CreateAnonymous(".usda")
    skel: dict = {}
    with Sdf.ChangeBlock():
        for track in animation.tracks:
            path = Sdf.Path(track.name)
            if track.joint is not None:
                skel.setdefault(path, []).append(track)
                continue
            src_prim = _src_prim(src, path)
            _write_xform(layer, _prim_spec(layer, path, "Xform", src, layout), track, ops, precision, src_prim)
        for path, tracks in skel.items():
            _write_skel(layer, _prim_spec(layer, path, "SkelAnimation", src, layout), tracks, _src_prim(src, path))
        default_prim = None
        if src is not None and src.GetRootLayer().defaultPrim:
            default_prim = src.GetRootLayer().defaultPrim
        elif layout != "delta" and layer.rootPrims:
            default_prim = layer.rootPrims[0].name
        _set_metadata(layer, animation, sublayer, default_prim)
    return layer


def _src_prim(src, path):
    prim = src.GetPrimAtPath(path) if src is not None else None
    return prim if prim is not None and prim.IsValid() else None


def _asset_path(target: str, folder: str) -> str:
    rel = os.path.relpath(os.path.abspath(target), os.path.abspath(folder)).replace(os.sep, "/")
    return rel if rel.startswith(".") else "./" + rel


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
        sublayer = _asset_path(animation.source_path, os.path.dirname(os.path.abspath(file)))
    elif src is not None and usd_layout == "flatten":
        sublayer = os.path.abspath(animation.source_path).replace(os.sep, "/")
    else:
        sublayer = None
    layer = _build_layer(animation, src, usd_layout, usd_ops, precision, sublayer)
    if usd_layout == "flatten" and src is not None:
        with _captured_diagnostics():
            layer = Usd.Stage.Open(layer).Flatten()
        layer.documentation = "Baked by keybake (flattened)"
    _export(layer, str(tmp_path), file)


def _export(layer: Sdf.Layer, path: str, file: str) -> None:
    args = {} if path.lower().endswith(".usda") else {"format": "usdc"}  # .usd: crate, whatever the env says
    with _captured_diagnostics():
        try:
            ok = layer.Export(path, args=args)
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
