"""Write a :class:`~keybake.skin.bake.SkinBake` as a mesh sequence, one file per sample, through trimesh.

``OUT_####.ply`` (or ``.obj``, ``.glb``, ``.stl``): the run of ``#`` is
replaced by the sample's index, zero-padded to the run's length (at least
enough digits for the last index).  Each file holds every baked ``Mesh`` of
the stage (or every skinned glTF mesh primitive) in the bake's space —
**world space** by default (a mesh sequence has no hierarchy), or the
skeleton's (``space="skel"``) — its polygons fan-triangulated.  Samples are
skinned and written in blocks (about ``bake.block`` (sample, vertex) pairs).  Prims without faces (curves, points) and prims
baked as transforms are not in the sequence (reported).  Files are written
atomically one by one; a failure leaves the files already written.
"""
from __future__ import annotations

import os
import re

import numpy as np

from ..errors import KeybakeError, warn
from ..formats.atomic import atomic_output, check_destination

__all__ = ["SEQUENCE_EXTENSIONS", "is_sequence", "sequence_paths", "save_sequence"]

SEQUENCE_EXTENSIONS = (".ply", ".obj", ".glb", ".stl")
_RUN = re.compile(r"#+")


def is_sequence(path) -> bool:
    """True for an output like ``frames/body_####.ply`` (a mesh-sequence extension and a run of ``#``)."""
    path = str(path)
    return os.path.splitext(path)[1].lower() in SEQUENCE_EXTENSIONS and bool(_RUN.search(os.path.basename(path)))


def sequence_paths(pattern: str, count: int) -> list:
    """The ``count`` file names of ``pattern`` (its last run of ``#`` replaced by 0, 1, …)."""
    folder, name = os.path.split(str(pattern))
    runs = list(_RUN.finditer(name))
    if os.path.splitext(name)[1].lower() not in SEQUENCE_EXTENSIONS or not runs:
        raise KeybakeError(f"expected a mesh-sequence name like body_####.ply ({', '.join(SEQUENCE_EXTENSIONS)}), "
                           f"got {name!r}", file=str(pattern))
    run = runs[-1]
    width = max(len(run.group()), len(str(max(count - 1, 0))))
    return [os.path.join(folder, f"{name[:run.start()]}{i:0{width}d}{name[run.end():]}") for i in range(count)]


def _faces(prim) -> np.ndarray | None:
    """Fan triangles (F, 3) of a Mesh's polygons, or None for a prim without faces."""
    from pxr import UsdGeom

    if not prim.IsA(UsdGeom.Mesh):
        return None
    mesh = UsdGeom.Mesh(prim)
    counts = np.array(mesh.GetFaceVertexCountsAttr().Get() or [], dtype=np.intp)
    indices = np.array(mesh.GetFaceVertexIndicesAttr().Get() or [], dtype=np.intp)
    if counts.sum() != len(indices):
        raise KeybakeError(f"faceVertexCounts: expected counts adding up to the {len(indices)} faceVertexIndices, "
                           f"got {int(counts.sum())}", track=str(prim.GetPath()))
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    # polygon with n corners: triangles (0, k, k + 1) for k = 1 … n − 2, all polygons at once
    tri = np.maximum(counts - 2, 0)
    poly = np.repeat(np.arange(len(counts)), tri)
    k = np.arange(tri.sum()) - np.repeat(np.cumsum(tri) - tri, tri) + 1
    first = starts[poly]
    return np.stack([indices[first], indices[first + k], indices[first + k + 1]], axis=1)


def _world(stage, path: str, local: np.ndarray, times) -> np.ndarray:
    """(S, V, 3) points of ``path`` from its own space to world space, as OpenUSD composes the prim."""
    from pxr import Usd, UsdGeom

    prim = stage.GetPrimAtPath(path)
    out = np.empty_like(local)
    for i, t in enumerate(times):  # one C++ call per sample: the stage's own composition
        m = np.array(UsdGeom.XformCache(Usd.TimeCode(float(t))).GetLocalToWorldTransform(prim))
        out[i] = local[i] @ m[:3, :3] + m[3, :3]
    return out


def _meshes(bake, pattern: str, stage) -> list:
    """(path, faces) of every prim with faces (its own, or the prim's USD Mesh polygons); warnings for the rest."""
    meshes = []
    for path, prim in bake.prims.items():
        faces = prim.faces if prim.faces is not None else _faces(stage.GetPrimAtPath(path)) if stage else None
        if faces is None:
            warn("not a Mesh (no faces): left out of the mesh sequence", file=pattern, track=path)
            continue
        meshes.append((path, faces))
    for path in bake.transforms:
        warn("baked as a transform, not points: left out of the mesh sequence", file=pattern, track=path)
    if not meshes:
        raise KeybakeError("expected at least one skinned Mesh for a mesh sequence, got none", file=pattern)
    return meshes


def save_sequence(bake, pattern) -> list:
    """Write one mesh file per sample, in blocks of samples; returns the paths written.

    Points in ``prim`` space are moved to world space (the prims' USD
    transforms); ``world`` and ``skel`` points are written as baked.
    """
    import trimesh

    from ..formats.usd.diagnostics import open_stage

    source = bake.animation.source_path
    stage = open_stage(source, source) if bake.space == "prim" or any(
        p.faces is None for p in bake.prims.values()) else None
    paths = sequence_paths(pattern, len(bake.times))
    check_destination(paths[0])
    meshes = _meshes(bake, str(pattern), stage)
    offsets = np.cumsum([0] + [bake.prims[p].vertices for p, _ in meshes])
    faces = np.concatenate([f + o for (_, f), o in zip(meshes, offsets)])
    mesh = None
    for ss in bake.sample_slices(int(offsets[-1])):
        block = []
        for path, _ in meshes:
            _, pts = next(bake.blocks(path, slices=[ss]))
            block.append(_world(stage, path, pts, bake.times[ss]) if bake.space == "prim" else pts)
        vertices = np.concatenate(block, axis=1)
        for i, target in zip(range(ss.start, ss.stop), paths[ss]):
            # one Trimesh for the whole sequence: a new one per frame lives in reference cycles
            # (freed only by the garbage collector), each holding its frame's points
            if mesh is None:
                mesh = trimesh.Trimesh(vertices=vertices[i - ss.start], faces=faces, process=False)
            else:
                mesh.vertices = vertices[i - ss.start]
            with atomic_output(target) as tmp:
                mesh.export(tmp, file_type=os.path.splitext(target)[1][1:].lower())
    return paths
