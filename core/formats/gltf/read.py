"""Read node animations from glTF 2.0 (``.gltf`` with external or data-URI buffers, ``.glb``).

Each animated node becomes one :class:`~keybake.model.Track`:

* ``name`` -- the node's path of names from its scene root
  (``/Armature/Hips``), each name made a valid USD prim name (other
  characters become ``_``, a leading digit gets ``_``, an unnamed node is
  ``node<index>``) and unique among its siblings (``_1``, ``_2``);
* ``parent`` -- the nearest animated ancestor;
* ``times`` -- the union of the node's channels' key times, seconds × ``tcps``;
* channels the node does not animate come from its rest TRS (or its matrix,
  decomposed);
* ``origin`` -- a :class:`~keybake.formats.gltf.sampler.GltfOrigin`, the
  sampler semantics (STEP, LINEAR/slerp, CUBICSPLINE) for ``--method source``.

The mapping from track names to node indices is in each ``Track.source``
(``glTF node 3 'arm.L': rotation LINEAR``, which ``inspect`` prints) and,
with the file's animations, in ``Animation.metadata["gltf"]`` (``{"nodes": {track: {"node": i,
"name": original}}, "animations": [...], "baked": [indices]}``).  glTF is
Y-up in metres: the metadata states ``upAxis = "Y"``, ``metersPerUnit = 1``.
"""
from __future__ import annotations

import os

import numpy as np

from ...errors import KeybakeError, warn
from ...matrix import trs_from_matrix
from ...model import UNIT_TOL, Animation, Track
from .container import COMPONENTS, load_document, node_names
from .sampler import INTERPOLATIONS, Curve, GltfOrigin

__all__ = ["read_gltf", "select_animations", "TRS_WIDTH"]

TRS_WIDTH = {"translation": 3, "rotation": 4, "scale": 3}


def read_gltf(path: str, *, label: str | None = None, animation=None, tcps: float = 24.0, **_ignored) -> Animation:
    """Read ``path`` into an :class:`Animation`.

    Parameters
    ----------
    path : str
    label : str, optional
        Name of the input in messages (default ``path``).
    animation : str or int, optional
        The clip to read, by name or index; default: all clips when no node
        and path is animated by two of them, else the first (with a warning).
    tcps : float
        Time codes per second of the result (keys at ``seconds * tcps``).
    """
    label = label or path
    tcps = _positive(tcps, label)
    doc = load_document(path, label)
    chosen = select_animations(doc.gltf, animation, label)
    paths, parents = node_names(doc.gltf, label)
    curves = _read_curves(doc, chosen, tcps)
    animated = sorted(curves)
    tracks = []
    for node in animated:
        origin = GltfOrigin(node=node, curves=tuple(curves[node].values()), rest=_rest(doc, node))
        times = origin.key_times()
        t, r, s = origin.evaluate(times)
        parent = parents[node]
        while parent is not None and parent not in curves:
            parent = parents[parent]
        kinds = ", ".join(f"{c.path} {c.interpolation}" for c in origin.curves)
        original = doc.gltf.nodes[node].name
        named = f"node {node}" + ("" if original is None else f" {original!r}")
        try:
            tracks.append(Track(name=paths[node], times=times, translation=t, rotation=r, scale=s,
                                parent=None if parent is None else paths[parent], source=f"glTF {named}: {kinds}",
                                origin=origin))
        except KeybakeError as e:  # e.g. a zero scale: point at the sampler that holds it
            curve = origin.curve(e.channel) if e.channel else None
            time = float(times[e.key]) if e.key is not None and e.key < len(times) else None
            raise e.with_context(file=label, pointer=f"{curve.pointer}/output" if curve else f"/nodes/{node}",
                                 time=time)
    animations = doc.gltf.animations or []
    meta = {"upAxis": "Y", "metersPerUnit": 1.0, "gltf": {
        "nodes": {paths[n]: {"node": n, "name": doc.gltf.nodes[n].name} for n in animated},
        "animations": [{"index": i, "name": a.name, "channels": len(a.channels or [])} for i, a in enumerate(animations)],
        "baked": list(chosen)}}
    first, last = (min(float(t.times[0]) for t in tracks), max(float(t.times[-1]) for t in tracks)) if tracks else (None, None)
    return Animation(tracks=tracks, time_codes_per_second=tcps, frames_per_second=tcps, start_time_code=first,
                     end_time_code=last, metadata=meta, source_path=None if label == "-" else os.path.abspath(path))


def _positive(tcps, label) -> float:
    try:
        value = float(tcps)
    except (TypeError, ValueError):
        value = float("nan")
    if not (np.isfinite(value) and value > 0):
        raise KeybakeError(f"expected a positive number of time codes per second, got {tcps!r}", file=label,
                           param="tcps")
    return value


def _targets(anim) -> set:
    return {(c.target.node, c.target.path) for c in anim.channels or []
            if c.target is not None and c.target.node is not None and c.target.path in TRS_WIDTH}


def select_animations(gltf, animation, label: str) -> tuple:
    """Indices of the clips to bake (see :func:`read_gltf` for the rule)."""
    animations = gltf.animations or []
    if animation is not None and str(animation) != "":
        names = [a.name for a in animations]
        text = str(animation)
        if text in names:
            return (names.index(text),)
        if text.lstrip("-").isdigit() and 0 <= int(text) < len(animations):
            return (int(text),)
        listed = ", ".join(f"{i}: {n!r}" for i, n in enumerate(names)) or "none"
        raise KeybakeError(f"expected an animation name or index ({listed}), got {text!r}", file=label,
                           param="animation")
    seen: dict = {}
    clash = None
    for i, anim in enumerate(animations):
        for target in _targets(anim):
            if target in seen and clash is None:
                clash = (seen[target], i, target)
            seen.setdefault(target, i)
    if clash is None:
        return tuple(range(len(animations)))
    skipped = [f"{i} {animations[i].name!r}" for i in range(1, len(animations))]
    first, other, (node, path) = clash
    warn(f"animations {first} and {other} both animate node {node} {path}: baking only animation 0 "
         f"{animations[0].name!r}, skipped {', '.join(skipped)} - choose one by name or index",
         file=label, pointer=f"/animations/{other}", param="animation")
    return (0,)


def _read_curves(doc, chosen, tcps) -> dict:
    """``{node: {path: Curve}}`` for the TRS channels of the chosen clips; warnings for the rest."""
    curves: dict = {}
    for a in chosen:
        anim = doc.gltf.animations[a]
        for c, channel in enumerate(anim.channels or []):
            where = f"/animations/{a}/channels/{c}"
            target = channel.target
            node, path = (target.node, target.path) if target is not None else (None, None)
            if path == "weights":
                warn(f"morph-target weights of node {node} are not baked (glTF node transforms only)",
                     file=doc.label, pointer=where)
                continue
            pointer_ext = (getattr(target, "extensions", None) or {}).get("KHR_animation_pointer")
            if path == "pointer" or pointer_ext is not None:
                aim = (pointer_ext or {}).get("pointer", "?")
                warn(f"KHR_animation_pointer channel ({aim}) is not baked", file=doc.label, pointer=where)
                continue
            if node is None or path not in TRS_WIDTH:
                warn(f"channel with target node {node} path {path!r} is not baked", file=doc.label, pointer=where)
                continue
            if not 0 <= node < len(doc.gltf.nodes or []):
                raise doc.error(f"expected a node index below {len(doc.gltf.nodes or [])}, got {node}", f"{where}/target/node")
            if path in curves.get(node, {}):
                warn(f"node {node} {path} is animated twice; the later channel is ignored", file=doc.label, pointer=where)
                continue
            curves.setdefault(node, {})[path] = _curve(doc, a, channel.sampler, path, tcps, where)
    return curves


def time_codes(seconds: np.ndarray, tcps: float) -> np.ndarray:
    """Key times (n,) in time codes: ``seconds × tcps``, each snapped to the nearest 1/1000 time code whose
    float32 seconds are the stored ones.

    glTF stores seconds as float32: a key written at time code 10 (10/24 s)
    reads back as 9.99999976, which a sample at 10 would fall after.  The
    snap changes a time by less than the float32 rounding of its seconds.
    """
    times = seconds * tcps
    snapped = np.round(times * 1000.0) / 1000.0
    same = np.float32(snapped / tcps) == np.float32(seconds)
    return np.where(same & (np.float32(seconds) == seconds), snapped, times)


def _curve(doc, a: int, s: int, path: str, tcps: float, channel_where: str) -> Curve:
    samplers = doc.gltf.animations[a].samplers or []
    if not isinstance(s, int) or not 0 <= s < len(samplers):
        raise doc.error(f"expected a sampler index below {len(samplers)}, got {s}", f"{channel_where}/sampler")
    sampler = samplers[s]
    where = f"/animations/{a}/samplers/{s}"
    interp = sampler.interpolation or "LINEAR"
    if interp not in INTERPOLATIONS:
        raise doc.error(f"expected interpolation {', '.join(INTERPOLATIONS)}, got {interp!r}", f"{where}/interpolation")
    seconds = doc.accessor(sampler.input)
    if seconds.shape[1] != 1 or len(seconds) == 0:
        raise doc.error(f"expected a non-empty SCALAR input, got {len(seconds)} x {seconds.shape[1]}", f"{where}/input")
    seconds = seconds[:, 0]
    bad = np.flatnonzero(~np.isfinite(seconds) | np.r_[False, seconds[1:] <= seconds[:-1]])
    if bad.size:
        raise doc.error(f"expected strictly increasing finite key times, got {seconds[bad[0]]!r} at key {bad[0]}",
                        f"{where}/input")
    out = doc.accessor(sampler.output)
    width = TRS_WIDTH[path]
    per_key = 3 if interp == "CUBICSPLINE" else 1
    if out.shape != (len(seconds) * per_key, width):
        raise doc.error(f"expected {len(seconds) * per_key} x {width} {path} values for {len(seconds)} {interp} keys, "
                        f"got {out.shape[0]} x {out.shape[1]}", f"{where}/output")
    if not np.all(np.isfinite(out)):
        raise doc.error("expected finite numbers, got NaN or Inf", f"{where}/output")
    if path == "rotation":
        out = out[:, [3, 0, 1, 2]]  # glTF x, y, z, w -> w first
    a_tan = b_tan = None
    if per_key == 3:
        a_tan, out, b_tan = out[0::3], out[1::3], out[2::3]
    if path == "rotation":
        out = _unit_rotations(doc, out, sampler.output, where)
    return Curve(path=path, interpolation=interp, seconds=seconds, times=time_codes(seconds, tcps), values=out,
                 in_tangents=a_tan, out_tangents=b_tan, pointer=where)


def _unit_rotations(doc, q: np.ndarray, accessor: int, where: str) -> np.ndarray:
    """Normalise rotation keys; warn beyond the tolerance of the stored type."""
    norm = np.linalg.norm(q, axis=1)
    if np.any(norm < 1e-12):
        k = int(np.flatnonzero(norm < 1e-12)[0])
        raise doc.error(f"expected non-zero rotation quaternions, got length {norm[k]:.3g} at key {k}", f"{where}/output")
    dtype = np.dtype(COMPONENTS[doc.gltf.accessors[accessor].componentType])
    # quantised rotations are off unit by up to a few steps of their integer type
    tol = UNIT_TOL if dtype.kind == "f" else 4.0 / (2.0 ** (dtype.itemsize * 8 - (dtype.kind == "i")) - 1)
    off = np.abs(norm - 1.0) > tol
    if off.any():
        k = int(np.flatnonzero(off)[0])
        more = f" (and {int(off.sum()) - 1} more)" if off.sum() > 1 else ""
        warn(f"non-unit rotation key {k} (length {norm[k]:.9g}) normalised{more}", file=doc.label,
             pointer=f"{where}/output", key=k)
    return q / norm[:, None]


def _rest(doc, node: int) -> tuple:
    """Rest translation, rotation (w first) and scale of a node (its matrix decomposed if it has one)."""
    n = doc.gltf.nodes[node]
    if n.matrix is not None and list(n.matrix) != [1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1]:
        m = np.asarray(n.matrix, dtype=np.float64).reshape(4, 4).T  # column-major -> column-vector matrix
        t, q, s, _sheared = trs_from_matrix(m[None])
        return t[0], q[0], s[0]
    t = np.asarray(n.translation if n.translation is not None else [0, 0, 0], dtype=np.float64)
    xyzw = np.asarray(n.rotation if n.rotation is not None else [0, 0, 0, 1], dtype=np.float64)
    s = np.asarray(n.scale if n.scale is not None else [1, 1, 1], dtype=np.float64)
    q = xyzw[[3, 0, 1, 2]]
    return t, q / np.linalg.norm(q), s
