"""OpenUSD writer.

``.usda`` output is text generated straight from numpy (:mod:`.text`:
shortest round-trip decimals).  ``.usdc`` output (and the session layer of a
flatten) is built in memory (:mod:`.layer`): the layer's structure as small
text that Sdf parses, then every time sample through
``Sdf.Layer.SetTimeSample`` from ``Vt`` arrays, which is cheaper than having
Sdf parse the samples as text; a ``.usdc`` is saved as crate data without an
export copy.  Both routes hold the same values.  See ``docs/usd.md`` for layouts, op
choices and precision.

Every output reopens and nothing is lost; all of it is checked before the
file is written (a refusal leaves any existing output as it was):

* track names as prim paths, collisions refused -- :mod:`.names`;
* the sublayer path anchored where the file really lands (absolute for
  standard output) -- :mod:`.anchor`;
* op names, value types (precision ``source`` by default), Euler angles and
  sparse constant channels -- :mod:`.ops`;
* values against their types (overflow, scales that would round to 0, NaN)
  -- :mod:`.values`;
* an overlay or delta is never written over a layer of its own input.

Quaternions: keybake stores (w, x, y, z); ``Gf.Quat*`` and ``.usda`` text
are real-first too, but numpy views of ``Vt.Quat*Array`` are (x, y, z, w).
Matrices: keybake is column-vector, ``GfMatrix4d`` is row-vector.
"""
from __future__ import annotations

import os
import tempfile

import numpy as np
from pxr import Sdf, Usd, UsdGeom, UsdSkel

from ...errors import KeybakeError, expect_choice
from ...model import Animation, Track
from . import PRECISIONS, USD_EXTENSIONS, USD_LAYOUTS, USD_OPS, USD_WRITE_EXTENSIONS
from .anchor import asset_text, same_file, sublayer_path
from .diagnostics import captured_diagnostics, open_stage, stream_stage
from .names import group_tracks, usda_string
from .ops import OP_SUFFIX, Op, xform_ops
from .layer import Samples, export, session_layer, write_crate
from .text import declaration, default_value_bytes, time_samples_bytes
from .values import first_unwritable, is_constant, refusal

__all__ = ["write_usd", "dumps_usd", "OP_SUFFIX"]

#: SkelAnimation arrays: the schema's fixed types.
_SKEL_CHANNELS = (("translations", "float3[]", "float", "translation"),
                  ("rotations", "quatf[]", "float", "rotation"),
                  ("scales", "half3[]", "half", "scale"))


def _op_text(op: Op, times, indent: str, single_sample: bool, pending) -> bytes:
    """The op's text: its default, its time samples, or (``pending`` a list) its declaration.

    With ``pending``, the samples are appended to it as :class:`.layer.Samples`
    and authored through the Sdf API once the text is parsed.
    """
    if op.constant and not single_sample:
        return default_value_bytes(op.type_name, op.name, op.values[0], indent, op.precision)
    if single_sample:
        times, values = times[:1], op.values[:1]
    else:
        values = op.values
    if pending is None or not len(times):  # no samples: the text's empty block is what says so
        return time_samples_bytes(op.type_name, op.name, times, values, indent, op.precision)
    pending.append(Samples(op.name, op.type_name, times, values, op.precision))
    return declaration(op.type_name, op.name, indent)


def _xform_body(track: Track, ops: str, precision: str, src_prim, indent: str, sparse: bool, tol: float,
                world: bool = False, pending=None) -> bytes:
    """The ops plus a fresh ``xformOpOrder`` for one prim track.

    World-space keys (``world``) are authored under ``!resetXformStack!``, so
    the prim ignores its ancestors' transforms; its children, baked or not,
    compose under it as in the source.

    Sparse: a constant op is written as its default; when every op of the
    prim is constant, each is one time sample at the first time instead, so
    the prim still reads back as a (one-key) track.
    """
    plan, reset = xform_ops(track, ops, precision, src_prim, sparse=sparse, tol=tol)
    single = sparse and bool(plan) and all(op.constant for op in plan)
    parts = [_op_text(op, track.times, indent, single, pending) for op in plan]
    order = (["!resetXformStack!"] if reset or world else []) + [op.name for op in plan]  # keep the source's reset
    parts.append(f"{indent}uniform token[] xformOpOrder = [{', '.join(usda_string(n) for n in order)}]\n".encode())
    return b"".join(parts)


def _skel_body(tracks: list, src_prim, indent: str, sparse: bool, tol: float, pending=None) -> bytes:
    """``joints`` and ``translations`` / ``rotations`` / ``scales`` of one SkelAnimation.

    The schema fixes the types (float3[], quatf[], half3[]): a value they
    cannot hold is refused, naming the joint's track, the time and the value.
    """
    joints = [t.joint for t in tracks]
    if src_prim is not None:
        src_joints = [str(j) for j in (UsdSkel.Animation(src_prim).GetJointsAttr().Get() or [])]
        if len(src_joints) == len(joints) and set(src_joints) == set(joints):
            by_joint = {t.joint: t for t in tracks}
            tracks = [by_joint[j] for j in src_joints]
            joints = src_joints
    times = tracks[0].times
    for t in tracks[1:]:
        if t.times.shape != times.shape or np.any(t.times != times):
            raise KeybakeError("expected every joint of a SkelAnimation to share key times, got different ones "
                               "(resample the animation first)", track=t.label)
    channels = []
    for name, type_name, p, field in _SKEL_CHANNELS:
        for t in tracks:  # per joint, vectorised over samples
            found = first_unwritable(getattr(t, field), p, nonzero=field == "scale")
            if found is not None:
                raise refusal(found, track=t.label, channel=field, times=times,
                              widen=f"the SkelAnimation schema fixes {type_name} for {name}")
        values = np.stack([getattr(t, field) for t in tracks], axis=1)  # (n, J, k); quaternions w first
        channels.append(Op(name, type_name, p, values, sparse and is_constant(values, tol)))
    single = sparse and all(op.constant for op in channels)
    return b"".join([f"{indent}uniform token[] joints = [{', '.join(usda_string(j) for j in joints)}]\n".encode()]
                    + [_op_text(op, times, indent, single, pending) for op in channels])


# --------------------------------------------------------------------------
# writing: layer assembly
# --------------------------------------------------------------------------

class _Node:
    __slots__ = ("name", "children", "body", "kind")

    def __init__(self, name):
        self.name, self.children, self.body, self.kind = name, {}, b"", "Xform"


def _tree(entries) -> _Node:
    """Prim hierarchy of ``(Sdf.Path, body text, typeName)`` entries."""
    root = _Node("")
    for path, body, kind in entries:
        node = root
        for name in path.pathString.strip("/").split("/"):
            node = node.children.setdefault(name, _Node(name))
        node.body, node.kind = body, kind
    return root


def _body_indent(path: Sdf.Path) -> str:
    """Indentation of a prim's properties: one level per path element (``/World/Arm``: 8 spaces)."""
    return "    " * path.pathElementCount


def _emit(node: _Node, prefix: str, src, layout: str, depth: int, out: list) -> None:
    """Append the text (bytes) of ``node``'s children (``over`` where the source has the prim, else ``def``)."""
    indent = "    " * depth
    for name, child in node.children.items():
        path = f"{prefix}/{name}"
        exists = src is not None and src.GetPrimAtPath(path).IsValid()
        head = f'over "{name}"' if layout == "delta" or exists else f'def {child.kind} "{name}"'
        out.append(f"{indent}{head}\n{indent}{{\n".encode())
        out.append(child.body)
        _emit(child, path, src, layout, depth + 1, out)
        out.append(f"{indent}}}\n".encode())


def _header(animation: Animation, sublayer: str | None, default_prim: str | None) -> bytes:
    start, end = animation.start_time_code, animation.end_time_code
    if start is None or end is None:
        lo, hi = animation.key_time_range()
        start = lo if start is None else start
        end = hi if end is None else end
    meta = {}
    if default_prim:
        meta["defaultPrim"] = usda_string(default_prim)
    meta["doc"] = '"Baked by keybake"'
    meta["endTimeCode"] = repr(float(end))
    meta["framesPerSecond"] = repr(float(animation.frames_per_second))
    # Always authored (USD's fallbacks when unknown, which mean the same):
    # validators reject a stage that leaves them implicit.
    meta["metersPerUnit"] = repr(float(animation.metadata.get("metersPerUnit", UsdGeom.LinearUnits.centimeters)))
    meta["startTimeCode"] = repr(float(start))
    if sublayer is not None:
        meta["subLayers"] = f"[\n        {asset_text(sublayer)}\n    ]"
    meta["timeCodesPerSecond"] = repr(float(animation.time_codes_per_second))
    up = str(animation.metadata.get("upAxis", UsdGeom.GetFallbackUpAxis()))
    if up not in ("Y", "Z"):
        raise KeybakeError(f"upAxis: expected Y or Z, got {up!r}")
    meta["upAxis"] = f'"{up}"'
    lines = "".join(f"    {k} = {v}\n" for k, v in meta.items())
    return f"#usda 1.0\n(\n{lines})\n\n".encode()


def _source_stage(animation: Animation):
    """The composed input stage when the animation came from a USD file, else None."""
    src = animation.source_path
    if not src or os.path.splitext(str(src))[1].lower() not in USD_EXTENSIONS or not os.path.exists(src):
        return None
    return open_stage(str(src), str(src))


def _src_prim(src, path):
    prim = src.GetPrimAtPath(path) if src is not None else None
    return prim if prim and prim.IsValid() else None


def _layer_text(animation: Animation, src, layout: str, ops: str, precision: str, sublayer: str | None,
                sparse: bool, tol: float, pending: list | None = None) -> list:
    """The layer's ``.usda`` text as a list of bytes pieces (UTF-8).

    With ``pending`` (a list), time samples are only declared in the text and
    ``(prim path, Samples)`` pairs are appended to it (:mod:`.layer`).
    """
    xforms, skels = group_tracks(animation.tracks)  # every name checked before any text is made
    world = animation.space == "world"
    entries, skel_entries = [], []
    for path, track in xforms.items():
        mine = None if pending is None else []
        entries.append((path, _xform_body(track, ops, precision, _src_prim(src, path), _body_indent(path), sparse,
                                          tol, world, mine), "Xform"))
        if mine:
            pending.extend((path, s) for s in mine)
    for path, tracks in skels.items():
        mine = None if pending is None else []
        skel_entries.append((path, _skel_body(tracks, _src_prim(src, path), _body_indent(path), sparse, tol, mine),
                             "SkelAnimation"))
        if mine:
            pending.extend((path, s) for s in mine)
    entries += skel_entries
    root = _tree(entries)
    default_prim = None
    if src is not None and src.GetRootLayer().defaultPrim:
        default_prim = src.GetRootLayer().defaultPrim
    elif root.children and layout != "delta":
        default_prim = next(iter(root.children))
    out = [_header(animation, sublayer, default_prim)]
    _emit(root, "", src, layout, 0, out)
    return out


def _check_options(usd_layout, usd_ops, precision, constant_tol) -> None:
    for value, allowed, param in ((usd_layout, USD_LAYOUTS, "usd_layout"), (usd_ops, USD_OPS, "usd_ops"),
                                  (precision, PRECISIONS, "precision")):
        expect_choice(value, allowed, param)
    if not (isinstance(constant_tol, (int, float)) and np.isfinite(constant_tol) and constant_tol >= 0):
        raise KeybakeError(f"expected a finite number >= 0, got {constant_tol!r}", param="constant_tol")


def _refuse_source_layers(src, final: str, layout: str, file: str) -> None:
    """Refuse an overlay or delta written over a layer the input is made of."""
    root = src.GetRootLayer()
    for layer in src.GetUsedLayers():
        if layer.anonymous or not layer.realPath or not same_file(layer.realPath, final):
            continue
        what = ("an overlay would sublayer itself" if layout == "overlay"
                else "a delta holds only the baked overs and would replace the scene with them")
        which = "the output is the input" if layer == root else f"the output is a layer of the input ({layer.realPath})"
        raise KeybakeError(f"{which}: {what}; expected another output path (or {{usd_layout}} flatten to replace "
                           "the input)", file=file, mentions=("usd_layout",))


def write_usd(animation: Animation, tmp_path, *, final_path, usd_layout: str = "overlay", usd_ops: str = "trs",
              precision: str = "source", sparse: bool = False, constant_tol: float = 1e-12) -> None:
    """Write baked tracks as a USD layer.

    Everything is checked before the file is written: track names as prim
    paths and name collisions (:mod:`.names`), values against their types
    (:mod:`.values`, :mod:`.ops`), the output against the input's layers.

    Parameters
    ----------
    animation : Animation
    tmp_path : str
        Where to write (same extension as ``final_path``; renamed later).
    final_path : str or None
        The eventual output as the user named it; an overlay's sublayer path
        is anchored to where it really lands (:mod:`.anchor`).  None (or
        ``"-"``) for standard output: the sublayer path is then absolute.
    usd_layout : {"overlay", "flatten", "delta"}
        ``overlay`` sublayers ``animation.source_path`` and authors ``over``
        specs; ``flatten`` composes that (the bake as the strongest layer
        over the input's) and flattens it into one layer; ``delta`` writes
        the overs and metadata only.  Without a USD source, overlay and
        flatten author ``def Xform`` prims (no sublayer).  An overlay or
        delta is refused when the output is a layer of the input.
    usd_ops : {"trs", "matrix", "euler"}
    precision : {"source", "double", "float"}
        Value types of the ops (:mod:`.ops`): ``source`` keeps each source
        op's type (widened to double where a value does not fit); SkelAnimation
        arrays always use the schema's float3 / quatf / half3.
    sparse : bool
        Write a channel constant over the bake once (a default value, which
        overrides the input's time samples) and leave out identity ops the
        source prim does not have.
    constant_tol : float
        A channel is constant when ``|v_i - v_0| <= constant_tol * max(|v_0|, 1)``
        for every component of every sample.
    """
    to_stdout = final_path is None or str(final_path) == "-"
    file = "-" if to_stdout else str(final_path)
    try:
        _write(animation, str(tmp_path), file, to_stdout, usd_layout, usd_ops, precision, sparse, constant_tol)
    except KeybakeError as exc:
        raise exc.with_context(file=file)


def _write(animation, tmp_path, file, to_stdout, usd_layout, usd_ops, precision, sparse, constant_tol) -> None:
    _check_options(usd_layout, usd_ops, precision, constant_tol)
    ext = os.path.splitext(str(tmp_path))[1].lower()
    if ext not in USD_WRITE_EXTENSIONS:
        raise KeybakeError(f"cannot write {ext or 'files without an extension'}; expected .usda, .usdc or .usd "
                           "(.usdz is read-only)", file=file)
    src = _source_stage(animation)  # delta uses it too: op types, resetXformStack, joint order
    if src is None:
        src = stream_stage(animation, usd_layout, file)  # read from stdin: flatten still composes the whole stage
    if src is not None and usd_layout in ("overlay", "delta") and not to_stdout:
        _refuse_source_layers(src, file, usd_layout, file)
    sublayer = None
    if src is not None and usd_layout == "overlay":
        sublayer = sublayer_path(animation.source_path, None if to_stdout else file, file)
    as_text = ext == ".usda" and not (usd_layout == "flatten" and src is not None)
    pending = None if as_text else []
    text = _layer_text(animation, src, usd_layout, usd_ops, precision, sublayer, sparse, constant_tol, pending)
    if as_text:
        with open(tmp_path, "wb") as f:
            f.writelines(text)  # the pieces as they are: no copy of the whole layer
        return
    if usd_layout == "flatten" and src is not None:
        # the bake as the session layer: the strongest opinion, and no asset path to spell
        session = session_layer(text, pending, file)
        with captured_diagnostics():
            flat = Usd.Stage.Open(src.GetRootLayer(), session).Flatten()
        export(flat, str(tmp_path), file)
        return
    write_crate(text, pending, str(tmp_path), file)


def dumps_usd(animation: Animation, **options) -> bytes:
    """The ``.usda`` text of :func:`write_usd` for standard output (sublayer path absolute)."""
    with tempfile.TemporaryDirectory(prefix="keybake-") as tmp:
        path = os.path.join(tmp, "stdout.usda")
        write_usd(animation, path, final_path=None, **options)
        with open(path, "rb") as f:
            return f.read()
