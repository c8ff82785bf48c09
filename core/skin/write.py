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
time.  ``.usdc`` output imports that text and exports it as crate.
"""
from __future__ import annotations

import os

import numpy as np
from pxr import Sdf, Tf, UsdGeom

from ..errors import KeybakeError
from ..formats.atomic import atomic_output, check_destination
from ..formats.usd.anchor import same_file
from ..formats.usd.diagnostics import captured_diagnostics, open_stage, tf_messages
from ..formats.usd.text import time_samples
from .bake import SkinBake

__all__ = ["save_skin", "write_skin_overlay", "overlay_text", "SKIN_EXTENSIONS"]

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


def _bodies(bake: SkinBake, stage) -> dict:
    """Prim path -> (typeName for the over or "", attribute text with "\\0" for the indentation)."""
    out = {}
    for path in bake.roots:  # its extentsHint described the unbaked points: blocked
        hint = stage.GetPrimAtPath(path).GetAttribute("extentsHint") if stage is not None else None
        out[path] = ("Xform", "\0float3[] extentsHint = None\n" if hint and hint.HasAuthoredValue() else "")
    for path, pts in bake.points.items():
        text = time_samples("point3f[]", "points", bake.times, pts, "\0", "float")
        if path in bake.normals:
            text += time_samples("normal3f[]", "normals", bake.times, bake.normals[path], "\0", "float")
        if stage is None or UsdGeom.Boundable(stage.GetPrimAtPath(path)):
            extent = np.stack([pts.min(axis=1), pts.max(axis=1)], axis=1).astype(np.float32)
            text += time_samples("float3[]", "extent", bake.times, extent, "\0", "float")
        kind, before = out.get(path, ("", ""))
        out[path] = (kind, before + text)
    for path, local in bake.transforms.items():  # the prim's whole local transform: its op order replaced
        text = time_samples("matrix4d", "xformOp:transform", bake.times, np.swapaxes(local, 1, 2), "\0", "double")
        text += '\0uniform token[] xformOpOrder = ["xformOp:transform"]\n'
        kind, before = out.get(path, ("", ""))
        out[path] = (kind, before + text)
    return out


def _emit(tree: dict, bodies: dict, prefix: str, depth: int, out: list) -> None:
    indent = "    " * depth
    for name, children in tree.items():
        path = f"{prefix}/{name}"
        kind, body = bodies.get(path, ("", ""))
        out.append(f'{indent}over {kind + " " if kind else ""}"{name}"\n{indent}{{\n')
        out.append(body.replace("\0", "    " * (depth + 1)))
        _emit(children, bodies, path, depth + 1, out)
        out.append(f"{indent}}}\n")


def overlay_text(bake: SkinBake, sublayer: str | None, stage=None) -> str:
    """The overlay as ``.usda`` text (``sublayer``: the asset path of the input, or None)."""
    bodies = _bodies(bake, stage)
    tree: dict = {}
    for path in bodies:
        node = tree
        for name in Sdf.Path(path).pathString.strip("/").split("/"):
            node = node.setdefault(name, {})
    out = [_header(bake, sublayer)]
    _emit(tree, bodies, "", 0, out)
    return "".join(out)


def _sublayer(source: str, target: str) -> str:
    rel = os.path.relpath(os.path.abspath(source), os.path.dirname(os.path.abspath(target))).replace(os.sep, "/")
    if "@" in rel:
        raise KeybakeError(f"expected a sublayer path without '@', got {rel!r}", file=target)
    return rel if rel.startswith(".") else "./" + rel


def write_skin_overlay(bake: SkinBake, tmp_path, *, final_path=None) -> None:
    """Write the overlay to ``tmp_path`` (``.usda``, ``.usdc`` or ``.usd``); sublayer paths are relative to ``final_path``."""
    final = str(final_path or tmp_path)
    source = bake.animation.source_path
    if source and os.path.realpath(final) == os.path.realpath(source):
        raise KeybakeError("the output is the input: an overlay would sublayer itself; expected another output path",
                           file=final)
    ext = check_skin_output(final)
    stage = open_stage(source, source) if source else None
    for layer in stage.GetUsedLayers() if stage is not None else ():  # a sublayer of the input, by any path
        if not layer.anonymous and layer.realPath and same_file(layer.realPath, final):
            raise KeybakeError(f"the output is a layer of the input ({layer.realPath}): an overlay would sublayer "
                               "itself; expected another output path", file=final)
    text = overlay_text(bake, _sublayer(source, final) if source else None, stage)
    if ext == ".usda":
        with open(tmp_path, "w", encoding="utf-8") as f:
            f.write(text)
        return
    layer = Sdf.Layer.CreateAnonymous(".usda")
    with captured_diagnostics():
        try:
            if not layer.ImportFromString(text) or not layer.Export(str(tmp_path), args={"format": "usdc"}):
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
