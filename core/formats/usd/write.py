"""OpenUSD writer.

The layer is generated as ``.usda`` text straight from numpy
(:mod:`.text`: shortest round-trip decimals), which is several times faster than authoring
samples through the Sdf API; ``.usdc`` output imports that text into an
anonymous layer and exports it as crate.  See ``docs/usd.md`` for layouts,
op choices and precision.

Quaternions: keybake stores (w, x, y, z); ``Gf.Quat*`` and ``.usda`` text
are real-first too, but numpy views of ``Vt.Quat*Array`` are (x, y, z, w).
Matrices: keybake is column-vector, ``GfMatrix4d`` is row-vector.
"""
from __future__ import annotations

import os

import numpy as np
from pxr import Sdf, Tf, Usd, UsdGeom, UsdSkel

from ...errors import KeybakeError
from ...euler import euler_from_quat
from ...matrix import matrix_from_trs
from ...model import Animation, Track
from . import PRECISIONS, USD_EXTENSIONS, USD_LAYOUTS, USD_OPS, USD_WRITE_EXTENSIONS
from .diagnostics import captured_diagnostics, open_stage, tf_messages
from .read import AXIS_SLOT
from .text import time_samples

__all__ = ["write_usd", "OP_SUFFIX"]

#: Suffix for our ops where the source has an attribute of the same name and
#: another type (USD would warn about, and validators flag, the mismatch).
OP_SUFFIX = "keybake"

#: Op value types by precision (a ``transform`` is always ``matrix4d``).
_TYPES = {
    "double": dict(vec="double3", quat="quatd", scalar="double"),
    "float": dict(vec="float3", quat="quatf", scalar="float"),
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
    ty, times = _TYPES[precision], track.times
    parts, order = [], []

    def add(base, type_name, values, value_precision=precision):
        name = _op_name(base, type_name, src_prim)
        parts.append(time_samples(type_name, name, times, values, indent, value_precision))
        order.append(name)

    if ops == "matrix":
        m = matrix_from_trs(track.translation, track.rotation, track.scale)
        add("xformOp:transform", "matrix4d", np.swapaxes(m, 1, 2), "double")  # row-vector
    else:
        add("xformOp:translate", ty["vec"], track.translation)
        if ops == "trs":
            add("xformOp:orient", ty["quat"], track.rotation)
        else:
            deg, eorder = _euler_angles(track)
            if eorder in AXIS_SLOT:
                add(f"xformOp:rotate{eorder}", ty["scalar"], deg[:, AXIS_SLOT[eorder]])
            else:
                add(f"xformOp:rotate{eorder}", ty["vec"], deg)
        add("xformOp:scale", ty["vec"], track.scale)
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
                               "(resample the animation first)", track=t.label)
    tr = np.stack([t.translation for t in tracks], axis=1)
    q = np.stack([t.rotation for t in tracks], axis=1)  # (n, J, 4) w first, as usda text wants
    sc = np.stack([t.scale for t in tracks], axis=1)
    joint_list = ", ".join(f'"{name}"' for name in joints)
    return "".join([
        f"{indent}uniform token[] joints = [{joint_list}]\n",
        time_samples("float3[]", "translations", times, tr, indent, "float"),
        time_samples("quatf[]", "rotations", times, q, indent, "float"),
        time_samples("half3[]", "scales", times, sc, indent, "half"),
    ])


# --------------------------------------------------------------------------
# writing: layer assembly
# --------------------------------------------------------------------------

def _check_prim_path(track: Track) -> Sdf.Path:
    if not Sdf.Path.IsValidPathString(track.name):
        raise KeybakeError(f"expected a USD prim path like /World/Arm as the track name, got {track.name!r}",
                           track=track.label)
    p = Sdf.Path(track.name)
    if not (p.IsAbsolutePath() and p.IsPrimPath()) or p == Sdf.Path.absoluteRootPath:
        raise KeybakeError(f"expected an absolute USD prim path like /World/Arm as the track name, got {track.name!r}",
                           track=track.label)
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
    return open_stage(str(src), str(src))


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
    with captured_diagnostics():
        try:
            ok = layer.ImportFromString(text)
        except Tf.ErrorException as exc:  # pragma: no cover - our own text should always parse
            raise KeybakeError(f"internal error: generated USD text did not parse: {tf_messages(exc)}", file=file) from None
    if not ok:  # pragma: no cover
        raise KeybakeError("internal error: generated USD text did not parse", file=file)
    return layer


def write_usd(animation: Animation, tmp_path, *, final_path, usd_layout: str = "overlay", usd_ops: str = "trs",
              precision: str = "double") -> None:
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
    if ext not in USD_WRITE_EXTENSIONS:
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
        with captured_diagnostics():
            flat = Usd.Stage.Open(layer).Flatten()
        _export(flat, str(tmp_path), file)
    elif ext == ".usda":
        with open(tmp_path, "w", encoding="utf-8") as f:
            f.write(text)
    else:
        _export(_import_text(text, file), str(tmp_path), file)


def _export(layer: Sdf.Layer, path: str, file: str) -> None:
    with captured_diagnostics():
        try:
            ok = layer.Export(path, args={"format": "usdc"} if not path.lower().endswith(".usda") else {})
        except Tf.ErrorException as exc:
            raise KeybakeError(f"could not write the USD layer: {tf_messages(exc)}", file=file) from None
    if not ok:
        raise KeybakeError("could not write the USD layer", file=file)
