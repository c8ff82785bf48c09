"""Write baked animation as glTF 2.0 (``.gltf`` with a data-URI buffer, or ``.glb``).

Two cases:

* **The source is glTF** (``Animation.source_path`` is an existing .gltf/.glb):
  the output is that asset with the baked clip replacing the clip(s) it was
  read from (same place in ``animations``; other clips kept).  All source
  buffers are concatenated, byte for byte, into the output's one buffer
  (bufferView offsets moved accordingly) and the new keys appended after
  them, so meshes, skins, inverseBindMatrices and images are untouched.
  Channels of the replaced clip that were not baked (morph weights,
  KHR_animation_pointer, nodes whose tracks were not selected) are carried
  over unchanged.  The old clip's
  accessors stay in the buffer (unused) rather than renumbering the asset.
* **Otherwise** a glTF of nodes: one node per track, nested by ``parent``
  and by the track's path (``/Arm/Hand`` gives nodes ``Arm`` > ``Hand``,
  static nodes for missing ancestors), rest TRS = the first key.

Keys: float32; sampler inputs carry min/max; times are seconds =
time code / ``timeCodesPerSecond``, not shifted, so the first key is at the
bake start (shifted to 0, with a warning, only if it would be negative:
glTF times must be ≥ 0).  Rotations are written x, y, z, w, sign-continuous.
``gltf_interpolation``: ``linear`` (LINEAR), ``step`` (STEP) or
``cubicspline`` (CUBICSPLINE with finite-difference tangents -- central
differences per second, one-sided at the ends -- until a ``cubic`` method
provides derivatives).

Units: glTF is Y-up in metres.  An animation whose metadata says
``upAxis = "Z"`` and/or ``metersPerUnit = m`` is converted: every track's
local transform is conjugated by ``C = m · R_x(-90°)`` (``(x, y, z) -> m (x,
z, -y)``), i.e. translations ``m (x, z, -y)``, quaternions ``(w, x, z, -y)``,
scales ``(sx, sz, sy)``; exact for whole hierarchies.  Missing metadata
means the numbers are already glTF's.
"""
from __future__ import annotations

import base64
import json
import os
import struct

import numpy as np

from ...errors import KeybakeError, warn
from ...quaternion import quat_make_continuous
from .container import load_document, node_names, raw_json
from .read import TRS_WIDTH

__all__ = ["write_gltf", "to_gltf_axes", "INTERPOLATION"]

INTERPOLATION = {"linear": "LINEAR", "step": "STEP", "cubicspline": "CUBICSPLINE"}
GLTF_EXTENSIONS = (".gltf", ".glb")


def write_gltf(animation, tmp_path: str, *, final_path: str | None = None, gltf_interpolation: str = "linear",
               **_ignored) -> None:
    """Write ``animation`` to ``tmp_path`` (``final_path`` is where it will live; relative URIs follow it)."""
    final_path = final_path or tmp_path
    try:
        _write(animation, tmp_path, final_path, gltf_interpolation)
    except KeybakeError as e:
        raise e.with_context(file=final_path)


def _write(animation, tmp_path: str, final_path: str, gltf_interpolation: str) -> None:
    interp = INTERPOLATION.get(str(gltf_interpolation).lower())
    if interp is None:
        raise KeybakeError(f"expected one of {', '.join(INTERPOLATION)}, got {gltf_interpolation!r}",
                           param="gltf_interpolation")
    if animation.space == "world":  # e.g. a world-space JSON bake: its keys on nodes that keep their parents
        raise KeybakeError("expected local-space tracks for glTF, got world-space ones (a glTF node's transform "
                           "is relative to its parent node); write JSON or USD")
    tracks = to_gltf_axes(animation)
    keys = _Keys(animation, tracks, interp)
    source = animation.source_path
    if source and os.path.splitext(source)[1].lower() in GLTF_EXTENSIONS and os.path.isfile(source):
        doc, blob = _onto_source(animation, tracks, keys, source, final_path)
    else:
        if "gltf" in animation.metadata:  # read from a glTF on stdin (or one since deleted): nothing to copy from
            warn("the glTF asset the animation was read from is not a file here (standard input?): the output "
                 "holds only the baked nodes, without its meshes, skins or materials; read the asset by its path "
                 "to keep them", file=final_path)
        doc, blob = _nodes_asset(animation, tracks, keys)
    _dump(doc, blob, tmp_path)


def to_gltf_axes(animation) -> list:
    """The tracks' (translation, rotation w first, scale) in glTF's Y-up metres (see the module docstring)."""
    meta = animation.metadata
    up = str(meta.get("upAxis", "Y"))
    if up not in ("Y", "Z"):
        raise KeybakeError(f"upAxis: expected Y or Z, got {up!r}")
    m = float(meta.get("metersPerUnit", 1.0))
    out = []
    for t in animation.tracks:
        tr, q, s = t.translation, t.rotation, t.scale
        if up == "Z":
            tr = np.stack([tr[:, 0], tr[:, 2], -tr[:, 1]], axis=1)
            q = np.stack([q[:, 0], q[:, 1], q[:, 3], -q[:, 2]], axis=1)
            s = s[:, [0, 2, 1]]
        out.append((t, tr * m if m != 1.0 else tr, q, s))
    return out


class _Keys:
    """Accumulates the new animation's binary data, accessors and samplers."""

    def __init__(self, animation, tracks, interp: str):
        self.interp = interp
        self.tcps = animation.time_codes_per_second
        firsts = [float(t.times[0]) for t, *_ in tracks]
        start = min(firsts) / self.tcps if firsts else 0.0
        self.shift = -start if start < 0 else 0.0
        if self.shift:
            warn(f"key times start at {start:.6g} s; shifted by {self.shift:.6g} s (glTF times are >= 0)")
        self.blob = bytearray()
        self.views, self.accessors, self.samplers = [], [], []

    def _accessor(self, data: np.ndarray, kind: str, minmax: bool = False) -> int:
        data = np.ascontiguousarray(data, dtype="<f4")
        while len(self.blob) % 4:
            self.blob.append(0)
        self.views.append({"buffer": 0, "byteOffset": len(self.blob), "byteLength": data.nbytes})
        self.blob += data.tobytes()
        acc = {"bufferView": len(self.views) - 1, "componentType": 5126, "count": len(data), "type": kind}
        if minmax:
            acc["min"] = [float(data.min())]
            acc["max"] = [float(data.max())]
        self.accessors.append(acc)
        return len(self.accessors) - 1

    def samplers_for(self, track, translation, rotation, scale) -> dict:
        """``{path: sampler index}`` for one track's three channels."""
        seconds = (track.times / self.tcps + self.shift).astype(np.float32)
        if np.any(np.diff(seconds) <= 0):
            k = int(np.flatnonzero(np.diff(seconds) <= 0)[0]) + 1
            raise KeybakeError("expected key times distinct in float32 seconds, got two equal ones "
                               f"({float(track.times[k - 1])!r} and {float(track.times[k])!r})",
                               track=track.label, channel="times", key=k)
        inp = self._accessor(seconds, "SCALAR", minmax=True)
        rot = quat_make_continuous(rotation)[:, [1, 2, 3, 0]]
        out = {}
        for path, values in (("translation", translation), ("rotation", rot), ("scale", scale)):
            values = np.asarray(values, dtype=np.float64)
            if path == "rotation":
                values = values / np.linalg.norm(values, axis=1, keepdims=True)
            if self.interp == "CUBICSPLINE":
                tangent = finite_difference_tangents(seconds.astype(np.float64), values)
                values = np.stack([tangent, values, tangent], axis=1).reshape(-1, values.shape[1])
            self.samplers.append({"input": inp, "interpolation": self.interp,
                                  "output": self._accessor(values, f"VEC{TRS_WIDTH[path]}")})
            out[path] = len(self.samplers) - 1
        return out


def finite_difference_tangents(seconds: np.ndarray, values: np.ndarray) -> np.ndarray:
    """Tangents per second: central differences inside, one-sided at the ends, zero for one key."""
    if len(seconds) < 2:
        return np.zeros_like(values)
    grad = np.empty_like(values)
    grad[1:-1] = (values[2:] - values[:-2]) / (seconds[2:] - seconds[:-2])[:, None]
    grad[0] = (values[1] - values[0]) / (seconds[1] - seconds[0])
    grad[-1] = (values[-1] - values[-2]) / (seconds[-1] - seconds[-2])
    return grad


def _trs_fields(translation, rotation, scale) -> dict:
    q = rotation / np.linalg.norm(rotation)
    return {"translation": [float(x) for x in translation], "rotation": [float(x) for x in q[[1, 2, 3, 0]]],
            "scale": [float(x) for x in scale]}


def _channels(keys: _Keys, tracks, node_of) -> list:
    channels = []
    for track, tr, q, s in tracks:
        node = node_of(track)
        for path, sampler in keys.samplers_for(track, tr, q, s).items():
            channels.append({"sampler": sampler, "target": {"node": node, "path": path}})
    return channels


def _nodes_asset(animation, tracks, keys: _Keys):
    """A new asset: nodes from the tracks' paths and parents, carrying the animation."""
    nodes, roots, index = [], [], {}
    by_label = {t.label: t for t, *_ in tracks}

    def components(track) -> list:
        parts = [p for p in track.name.split("/") if p]
        return parts + ([p for p in track.joint.split("/") if p] if track.joint else [])

    def add(parent_key, name: str) -> int:
        key = (parent_key, name)
        if key not in index:
            nodes.append({"name": name})
            index[key] = len(nodes) - 1
            if parent_key is None:
                roots.append(index[key])
            else:
                nodes[parent_key].setdefault("children", []).append(index[key])
        return index[key]

    placed: dict = {}
    owned: set = set()  # nodes that carry a track: a second track never shares one
    visiting: set = set()

    def place(track) -> int:
        if track.label in placed:
            return placed[track.label]
        visiting.add(track.label)
        parts = components(track)
        parent = by_label.get(track.parent) if track.parent else None
        if parent is not None and (parent.label in placed or parent.label not in visiting):  # cut a parent cycle
            head, pparts = place(parent), components(parent)
            rest = parts[len(pparts):] if parts[:len(pparts)] == pparts and len(parts) > len(pparts) else parts[-1:]
        else:
            # an ancestor track it is not parented to (USD resetXformStack): a root node
            nested = any(_is_track(by_label, parts[:k]) for k in range(1, len(parts)))
            head, rest = None, (parts[-1:] if nested else parts)
        for name in rest[:-1]:
            head = add(head, name)
        name, n = rest[-1], 0
        while index.get((head, name)) in owned:
            n += 1
            name = f"{rest[-1]}_{n}"
        head = add(head, name)
        owned.add(head)
        placed[track.label] = head
        return head

    for track, tr, q, s in tracks:
        nodes[place(track)].update(_trs_fields(tr[0], q[0], s[0]))
    channels = _channels(keys, tracks, lambda t: placed[t.label])
    doc = {"asset": {"version": "2.0", "generator": "keybake"}, "scene": 0, "scenes": [{"nodes": roots}]}
    if nodes:
        doc["nodes"] = nodes
    if channels:
        doc["animations"] = [{"name": "keybake", "channels": channels, "samplers": keys.samplers}]
        doc["accessors"], doc["bufferViews"] = keys.accessors, keys.views
    return doc, bytes(keys.blob)


def _is_track(by_label, parts) -> bool:
    name = "/" + "/".join(parts)
    return any(t.name == name and not t.joint for t in by_label.values())


def _onto_source(animation, tracks, keys: _Keys, source: str, final_path: str):
    """The source asset with the baked clip in place of the clip(s) it was read from."""
    src = load_document(source, source)
    doc = raw_json(source, source)
    compressed = [e for e in doc.get("extensionsUsed", []) if "meshopt" in e.lower()]
    if compressed:  # its buffers hold compressed streams referenced by buffer index: not re-packed here
        raise KeybakeError(f"the source asset uses {compressed[0]}, which keybake cannot re-pack; "
                           "decompress it first (or write a node-only glTF from JSON)", file=source)
    paths, _parents = node_names(src.gltf, source)
    node_of_path = {p: i for i, p in enumerate(paths)}

    def node_of(track) -> int:
        if track.joint or track.name not in node_of_path:
            raise KeybakeError(f"expected a track naming a node of the source {os.path.basename(source)}, "
                               f"got {track.label!r}", track=track.label)
        return node_of_path[track.name]

    for track, tr, q, s in tracks:  # an animated node must not carry a matrix
        node = doc["nodes"][node_of(track)]
        if "matrix" in node:
            del node["matrix"]
            node.update(_trs_fields(tr[0], q[0], s[0]))
    blob, offsets = bytearray(), []
    for i in range(len(doc.get("buffers", []))):
        while len(blob) % 8:
            blob.append(0)
        offsets.append(len(blob))
        blob += src.buffer(i)[:doc["buffers"][i]["byteLength"]]
    for view in doc.get("bufferViews", []):
        view["byteOffset"] = view.get("byteOffset", 0) + offsets[view["buffer"]]
        view["buffer"] = 0
    while len(blob) % 8:
        blob.append(0)
    base_view, base_acc = len(doc.get("bufferViews", [])), len(doc.get("accessors", []))
    channels = _channels(keys, tracks, node_of)
    for view in keys.views:
        view["byteOffset"] += len(blob)
    for acc in keys.accessors:
        acc["bufferView"] += base_view
    samplers = [dict(s, input=s["input"] + base_acc, output=s["output"] + base_acc) for s in keys.samplers]
    blob += keys.blob
    doc["bufferViews"] = doc.get("bufferViews", []) + keys.views
    doc["accessors"] = doc.get("accessors", []) + keys.accessors
    _relocate_images(doc, source, final_path)
    doc["animations"] = _replace_clip(doc.get("animations", []), animation, channels, samplers)
    doc["buffers"] = [{"byteLength": len(blob)}]
    doc.setdefault("asset", {})["generator"] = "keybake"
    return doc, bytes(blob)


def _replace_clip(animations: list, animation, channels: list, samplers: list) -> list:
    """``animations`` with the baked clips replaced by one carrying ``channels`` (+ unbaked channels kept)."""
    baked = [i for i in animation.metadata.get("gltf", {}).get("baked", range(len(animations))[:1])
             if 0 <= i < len(animations)]
    written = {ch["target"]["node"] for ch in channels}
    for i in baked:  # keep what was not baked (morph weights, pointers, unselected nodes): never drop it
        old = animations[i]
        for ch in old.get("channels", []):
            target = ch.get("target", {})
            if target.get("path") in TRS_WIDTH and target.get("node") in written:
                continue
            samplers.append(old["samplers"][ch["sampler"]])
            channels.append(dict(ch, sampler=len(samplers) - 1))
    names = [animations[i].get("name") for i in baked if animations[i].get("name")]
    new = {"name": "+".join(names) if names else "keybake", "channels": channels, "samplers": samplers}
    if not channels:
        return [a for i, a in enumerate(animations) if i not in baked]
    at = min(baked) if baked else len(animations)
    kept = [a for i, a in enumerate(animations) if i not in baked]
    return kept[:at] + [new] + kept[at:]


def _relocate_images(doc: dict, source: str, final_path: str) -> None:
    """Relative image URIs made relative to the output's folder (the files are not copied)."""
    src_dir = os.path.dirname(os.path.abspath(source))
    out_dir = os.path.dirname(os.path.abspath(final_path))
    for image in doc.get("images", []):
        uri = image.get("uri")
        if uri and not uri.startswith("data:") and "://" not in uri:
            import urllib.parse

            target = os.path.join(src_dir, urllib.parse.unquote(uri))
            image["uri"] = urllib.parse.quote(os.path.relpath(target, out_dir).replace(os.sep, "/"))


def _dump(doc: dict, blob: bytes, path: str) -> None:
    """Write ``doc`` (+ ``blob`` as its buffer 0) as .glb or .gltf, chosen by ``path``'s extension."""
    if blob:
        doc["buffers"] = [{"byteLength": len(blob)}]
    else:
        doc.pop("buffers", None)
    if path.lower().endswith(".glb"):
        text = json.dumps(doc, separators=(",", ":"), allow_nan=False).encode()
        text += b" " * (-len(text) % 4)
        body = struct.pack("<I4s", len(text), b"JSON") + text
        if blob:
            padded = blob + b"\0" * (-len(blob) % 4)
            body += struct.pack("<I4s", len(padded), b"BIN\0") + padded
        with open(path, "wb") as f:
            f.write(struct.pack("<4sII", b"glTF", 2, 12 + len(body)) + body)
        return
    if blob:
        doc["buffers"][0]["uri"] = "data:application/octet-stream;base64," + base64.b64encode(blob).decode()
    with open(path, "w", encoding="utf-8") as f:
        json.dump(doc, f, indent=1, allow_nan=False)
        f.write("\n")
