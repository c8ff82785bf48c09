"""Write a :class:`~keybake.skin.bake.SkinBake` as a USD overlay.

The layer sublayers the input and authors, on each baked prim,
``point3f[] points.timeSamples`` (float, as the schema types them), the
skinned ``normal3f[] normals.timeSamples`` where it has vertex or
faceVarying normals, ``matrix4d xformOp:transform.timeSamples`` (and a new
``xformOpOrder``) on a rigidly skinned prim that is not point-based, and, for
boundables, ``float3[] extent.timeSamples`` (min and max of the baked
points), through keybake's shared ``.usda`` emitter
(:func:`keybake.formats.usd.text.time_samples`).  Each SkelRoot whose prims
were baked is re-typed ``Xform`` in the overlay (as ``UsdSkel.BakeSkinning``
does), so a UsdSkel-aware reader does not skin the baked points a second
time.  ``.usdc`` output writes that text to a temporary file and exports it
as crate.

Points and normals are computed and written in blocks of samples
(:meth:`~keybake.skin.result.SkinBake.blocks`, about ``bake.block``
(sample, vertex) pairs each), so one prim's baked points are never all in
memory for ``.usda`` output (``.usdc``: OpenUSD's layer holds every sample,
as float32, while it exports).
"""
from __future__ import annotations

import os

import numpy as np
from pxr import Sdf, Tf, UsdGeom

from ..errors import KeybakeError
from ..formats.atomic import atomic_output, check_destination
from ..formats.usd.diagnostics import captured_diagnostics, open_stage, tf_messages
from ..formats.usd.text import time_samples
from .bake import SkinBake

__all__ = ["save_skin", "write_skin_overlay", "overlay_text", "overlay_chunks", "SKIN_EXTENSIONS"]

SKIN_EXTENSIONS = (".usda", ".usdc", ".usd")


def _header(bake: SkinBake, sublayer: str | None) -> str:
    a, times = bake.animation, bake.times
    meta = [("doc", '"Skinning baked by keybake"'), ("endTimeCode", repr(float(times[-1]))),
            ("framesPerSecond", repr(float(a.frames_per_second))), ("startTimeCode", repr(float(times[0])))]
    if "metersPerUnit" in a.metadata:
        meta.append(("metersPerUnit", repr(float(a.metadata["metersPerUnit"]))))
    if sublayer is not None:
        meta.append(("subLayers", f"[\n        @{sublayer}@\n    ]"))
    meta.append(("timeCodesPerSecond", repr(float(a.time_codes_per_second))))
    if "upAxis" in a.metadata:
        meta.append(("upAxis", f'"{a.metadata["upAxis"]}"'))
    return "#usda 1.0\n(\n" + "".join(f"    {k} = {v}\n" for k, v in meta) + ")\n\n"


def _in_blocks(type_name: str, name: str, times, blocks, indent: str, precision: str):
    """``time_samples`` text of (slice, values) blocks, chunk by chunk: one attribute, samples in order."""
    tail = f"{indent}}}\n"
    head_done = False
    for ss, values in blocks:
        text = time_samples(type_name, name, times[ss], values, indent, precision)
        head, _, rest = text.partition("\n")
        if not head_done:
            yield head + "\n"
            head_done = True
        yield rest[:len(rest) - len(tail)]  # the samples, each ending ",\n"
    yield tail


def _prim_chunks(bake: SkinBake, path: str, boundable: bool, indent: str):
    """The baked attributes of one point-based prim: points and extent (one pass), then normals (another)."""
    extents = []

    def points():
        for ss, pts in bake.blocks(path):
            extents.append(np.stack([pts.min(axis=1), pts.max(axis=1)], axis=1))
            yield ss, pts

    yield from _in_blocks("point3f[]", "points", bake.times, points(), indent, "float")
    prim = bake.prims[path]
    if prim.normals is not None:
        yield from _in_blocks("normal3f[]", "normals", bake.times, bake.blocks(path, "normals"), indent, "float")
    if boundable:
        extent = np.concatenate(extents).astype(np.float32)
        yield time_samples("float3[]", "extent", bake.times, extent, indent, "float")


def _bodies(bake: SkinBake, stage) -> dict:
    """Prim path -> (typeName for the over or "", function of the indentation -> text chunks)."""
    out = {}

    def chain(*parts):
        return lambda indent: (chunk for part in parts for chunk in part(indent))

    for path in bake.roots:  # its extentsHint described the unbaked points: blocked
        hint = stage.GetPrimAtPath(path).GetAttribute("extentsHint") if stage is not None else None
        text = "float3[] extentsHint = None\n" if hint and hint.HasAuthoredValue() else ""
        out[path] = ("Xform", (lambda t: lambda indent: [indent + t] if t else [])(text))
    for path in bake.prims:
        boundable = stage is None or bool(UsdGeom.Boundable(stage.GetPrimAtPath(path)))
        body = (lambda p, b: lambda indent: _prim_chunks(bake, p, b, indent))(path, boundable)
        kind, before = out.get(path, ("", lambda indent: []))
        out[path] = (kind, chain(before, body))
    for path, local in bake.transforms.items():  # the prim's whole local transform: its op order replaced
        def body(indent, local=local):
            yield time_samples("matrix4d", "xformOp:transform", bake.times, np.swapaxes(local, 1, 2), indent, "double")
            yield f'{indent}uniform token[] xformOpOrder = ["xformOp:transform"]\n'
        kind, before = out.get(path, ("", lambda indent: []))
        out[path] = (kind, chain(before, body))
    return out


def _emit(tree: dict, bodies: dict, prefix: str, depth: int):
    indent = "    " * depth
    for name, children in tree.items():
        path = f"{prefix}/{name}"
        kind, body = bodies.get(path, ("", lambda indent: []))
        yield f'{indent}over {kind + " " if kind else ""}"{name}"\n{indent}{{\n'
        yield from body("    " * (depth + 1))
        yield from _emit(children, bodies, path, depth + 1)
        yield f"{indent}}}\n"


def _check_space(bake: SkinBake) -> None:
    if bake.space != "prim":
        raise KeybakeError(f"expected points in each prim's own space for a USD overlay, got {bake.space!r} space",
                           param="space")


def overlay_chunks(bake: SkinBake, sublayer: str | None, stage=None):
    """The overlay as ``.usda`` text, chunk by chunk (points computed block by block as they are written)."""
    _check_space(bake)
    bodies = _bodies(bake, stage)
    tree: dict = {}
    for path in bodies:
        node = tree
        for name in Sdf.Path(path).pathString.strip("/").split("/"):
            node = node.setdefault(name, {})
    yield _header(bake, sublayer)
    yield from _emit(tree, bodies, "", 0)


def overlay_text(bake: SkinBake, sublayer: str | None, stage=None) -> str:
    """The overlay as ``.usda`` text (``sublayer``: the asset path of the input, or None)."""
    return "".join(overlay_chunks(bake, sublayer, stage))


def _sublayer(source: str, target: str) -> str:
    rel = os.path.relpath(os.path.abspath(source), os.path.dirname(os.path.abspath(target))).replace(os.sep, "/")
    if "@" in rel:
        raise KeybakeError(f"expected a sublayer path without '@', got {rel!r}", file=target)
    return rel if rel.startswith(".") else "./" + rel


def write_skin_overlay(bake: SkinBake, tmp_path, *, final_path=None) -> None:
    """Write the overlay to ``tmp_path`` (``.usda``, ``.usdc`` or ``.usd``); sublayer paths are relative to ``final_path``."""
    final = str(final_path or tmp_path)
    _check_space(bake)
    source = bake.animation.source_path
    if source and os.path.realpath(final) == os.path.realpath(source):
        raise KeybakeError("the output is the input: an overlay would sublayer itself; expected another output path",
                           file=final)
    ext = check_skin_output(final)
    stage = open_stage(source, source) if source else None
    chunks = overlay_chunks(bake, _sublayer(source, final) if source else None, stage)
    text_path = str(tmp_path) if ext == ".usda" else str(tmp_path) + ".usda"
    try:
        with open(text_path, "w", encoding="utf-8") as f:
            f.writelines(chunks)
        if ext != ".usda":
            _export_crate(text_path, str(tmp_path), final)
    finally:
        if text_path != str(tmp_path) and os.path.exists(text_path):
            os.remove(text_path)


def _export_crate(text_path: str, tmp_path: str, final: str) -> None:
    """The ``.usda`` text at ``text_path`` exported as crate (the Sdf layer holds every sample while it does)."""
    with captured_diagnostics():
        try:
            layer = Sdf.Layer.OpenAsAnonymous(text_path)
            if layer is None or not layer.Export(tmp_path, args={"format": "usdc"}):
                raise KeybakeError("could not write the USD layer", file=final)
        except Tf.ErrorException as exc:
            raise KeybakeError(f"could not write the USD layer: {tf_messages(exc)}", file=final) from None


def check_skin_output(path) -> str:
    """Refuse, before any work, an output a skin overlay cannot be written to; returns its extension."""
    path = str(path)
    if path == "-":
        raise KeybakeError("expected an output file (an overlay sublayers its input by a relative path), "
                           "got '-' (stdout)", param="output")
    ext = os.path.splitext(path)[1].lower()
    if ext not in SKIN_EXTENSIONS:
        raise KeybakeError(f"cannot write {ext or 'files without an extension'}; expected .usda, .usdc or .usd",
                           file=path)
    check_destination(path)
    return ext


def save_skin(bake: SkinBake, path) -> None:
    """Write the overlay atomically (a failed write leaves any existing file as it was)."""
    check_skin_output(path)
    with atomic_output(str(path)) as tmp:
        write_skin_overlay(bake, tmp, final_path=str(path))
