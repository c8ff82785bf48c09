"""Bake the skinned meshes of a glTF 2.0 file (``.gltf``, ``.glb``) at any sample times.

glTF 2.0 §3.7.3 (Skins): a node with a ``mesh`` and a ``skin`` is skinned by
the skin's ``joints`` (node indices) and ``inverseBindMatrices`` (one per
joint, identity when absent); each primitive's vertex ``v`` has influences
``JOINTS_n`` / ``WEIGHTS_n`` (n = 0, 1, …, four per set), and::

    jointMatrix_j = globalTransform(joint_j) · inverseBindMatrix_j
    p'_v          = Σ_k w_vk · jointMatrix_{j_vk} · p_v             (LBS)

``globalTransform`` composes node transforms from the scene root (every
ancestor, animated or not); the transform of the skinned mesh node itself
is ignored, as the specification requires: ``p'`` is in the scene's (world)
space.  Matrices are column-vector 4×4 (glTF stores them column-major).

The joints' local transforms at the sample times come from keybake's glTF
reader: ``method`` = any registered method (the samplers' keys,
interpolated by keybake), or ``"source"``: each node's ``Track.origin``,
the samplers as glTF defines them (STEP, LINEAR/slerp, CUBICSPLINE).
``skinning="source"`` is the specification's LBS; ``"dqs"`` is keybake's
dual-quaternion skinning of the same joint matrices.

``space="skel"`` gives the points relative to the skeleton root's parent
(see :func:`skel_node`); docs/skinning.md states both spaces.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import KeybakeError, expect_choice, warn
from ..formats.gltf.container import load_document, node_names
from ..formats.gltf.read import read_gltf
from ..matrix import matrix_from_trs
from . import SKINNING_CHOICES
from .blend import DEFAULT_BLOCK, dqs, inverse_transpose, lbs, unit
from .result import SkinBake, SkinPrim, Windowed, sample_times

__all__ = ["GltfSkinnedMesh", "read_skinned_meshes", "bake_gltf_skinning", "skel_node", "GLTF_SPACES"]

#: Spaces a glTF bake can give (no USD prim space: nothing to overlay).
GLTF_SPACES = ("world", "skel")
_BLEND = {"source": lbs, "lbs": lbs, "dqs": dqs}
#: Primitive modes with faces: TRIANGLES, TRIANGLE_STRIP, TRIANGLE_FAN.
_TRIANGLES, _STRIP, _FAN = 4, 5, 6


@dataclass(frozen=True, eq=False)
class GltfSkinnedMesh:
    """One skinned mesh primitive.

    path : the mesh node's path (``/Figure``; ``/Figure/primitive1`` for a
    mesh's primitives after the first); node, skin : indices; points (V, 3)
    POSITION; normals (V, 3) NORMAL or None; joint_indices (V, K) into the
    skin's ``joints`` (K = 4 per JOINTS_n set); weights (V, K) as stored
    (WEIGHTS_n, normalised integers decoded); faces (F, 3) or None.
    """

    path: str
    node: int
    skin: int
    points: np.ndarray
    normals: np.ndarray | None
    joint_indices: np.ndarray
    weights: np.ndarray
    faces: np.ndarray | None


def _faces(doc, prim, count: int, where: str) -> np.ndarray | None:
    """Triangles (F, 3) of a primitive (TRIANGLES, TRIANGLE_STRIP, TRIANGLE_FAN), or None for points and lines."""
    mode = _TRIANGLES if prim.mode is None else prim.mode
    if mode not in (_TRIANGLES, _STRIP, _FAN):
        return None
    idx = (np.arange(count) if prim.indices is None else doc.accessor(prim.indices)[:, 0]).astype(np.intp)
    if idx.size and (idx.min() < 0 or idx.max() >= count):
        raise doc.error(f"expected vertex indices below {count}, got {int(idx.max())}", f"{where}/indices")
    if mode == _TRIANGLES:
        return idx[: len(idx) // 3 * 3].reshape(-1, 3)
    k = np.arange(max(len(idx) - 2, 0))
    if mode == _FAN:
        return np.stack([np.full_like(k, idx[0]) if len(idx) else k, idx[k + 1], idx[k + 2]], axis=1)
    odd = k % 2 == 1  # a strip's odd triangles swap two corners to keep the winding
    return np.stack([idx[k + odd], idx[k + 1 - odd], idx[k + 2]], axis=1)


def _influences(doc, attributes: dict, count: int, joints: int, where: str) -> tuple:
    """(V, 4n) joint indices and weights from JOINTS_0/WEIGHTS_0, JOINTS_1/WEIGHTS_1, …"""
    idx, weights, n = [], [], 0
    while f"JOINTS_{n}" in attributes and f"WEIGHTS_{n}" in attributes:
        j = doc.accessor(attributes[f"JOINTS_{n}"])
        w = doc.accessor(attributes[f"WEIGHTS_{n}"])
        if j.shape != (count, 4) or w.shape != (count, 4):
            raise doc.error(f"expected JOINTS_{n} and WEIGHTS_{n} of {count} x 4, got {j.shape[0]} x {j.shape[1]} "
                            f"and {w.shape[0]} x {w.shape[1]}", f"{where}/attributes/JOINTS_{n}")
        bad = (j < 0) | (j >= joints)
        if np.any(bad & (w != 0)):  # a zero weight's index does not matter
            v = int(np.flatnonzero((bad & (w != 0)).any(axis=1))[0])
            raise doc.error(f"expected joint indices below the skin's {joints} joints, got {int(j[v].max())} "
                            f"at vertex {v}", f"{where}/attributes/JOINTS_{n}")
        idx.append(np.where(bad, 0, j).astype(np.intp))
        weights.append(w)
        n += 1
    if not n:
        return None, None
    return np.concatenate(idx, axis=1), np.concatenate(weights, axis=1)


def read_skinned_meshes(doc, paths: list) -> list:
    """Every skinned mesh primitive of the document (nodes with both ``mesh`` and ``skin``)."""
    gltf, out = doc.gltf, []
    for n, node in enumerate(gltf.nodes or []):
        if node.mesh is None or node.skin is None:
            continue
        if not 0 <= node.skin < len(gltf.skins or []) or not 0 <= node.mesh < len(gltf.meshes or []):
            raise doc.error("expected a skin and a mesh index of the file", f"/nodes/{n}")
        joints = len(gltf.skins[node.skin].joints or [])
        prims = gltf.meshes[node.mesh].primitives or []
        for p, prim in enumerate(prims):
            where = f"/meshes/{node.mesh}/primitives/{p}"
            path = paths[n] if len(prims) == 1 else f"{paths[n]}/primitive{p}"
            attributes = {k: v for k, v in vars(prim.attributes).items() if v is not None}
            if "POSITION" not in attributes:
                warn("a primitive without POSITION: not baked", file=doc.label, pointer=where)
                continue
            points = doc.accessor(attributes["POSITION"])
            idx, weights = _influences(doc, attributes, len(points), joints, where)
            if idx is None:
                warn("a primitive of a skinned node without JOINTS_0 and WEIGHTS_0: not baked", file=doc.label,
                     pointer=where, track=path)
                continue
            if prim.targets:
                warn("morph targets are not applied (joint skinning only)", file=doc.label, pointer=where, track=path)
            normals = doc.accessor(attributes["NORMAL"]) if "NORMAL" in attributes else None
            out.append(GltfSkinnedMesh(path=path, node=n, skin=node.skin, points=points, normals=normals,
                                       joint_indices=idx, weights=weights, faces=_faces(doc, prim, len(points), where)))
    return out


def _rest_matrix(node) -> np.ndarray:
    """A node's local transform (4, 4) when not animated: its matrix, or T · R · S."""
    if node.matrix is not None:
        return np.asarray(node.matrix, dtype=np.float64).reshape(4, 4).T  # column-major storage
    t = node.translation if node.translation is not None else [0.0, 0.0, 0.0]
    x, y, z, w = node.rotation if node.rotation is not None else [0.0, 0.0, 0.0, 1.0]
    s = node.scale if node.scale is not None else [1.0, 1.0, 1.0]
    q = np.array([w, x, y, z], dtype=np.float64)
    return matrix_from_trs(np.asarray(t, float), q / np.linalg.norm(q), np.asarray(s, float))


def skel_node(gltf, skin) -> int | None:
    """The node whose global transform is the skin's skeleton space (None: the scene root, i.e. world).

    ``skin.skeleton`` names the skeleton root.  When it is itself one of the
    skin's joints, its motion is part of the skinning, so skeleton space is
    its parent's (the space its local transform is expressed in, like a USD
    Skeleton prim's); when it is an ancestor that is not a joint, its own.
    No ``skeleton``: the scene root (the specification: "joints transforms
    resolve to scene root").
    """
    root = gltf.skins[skin].skeleton
    if root is None:
        return None
    if root in (gltf.skins[skin].joints or []):
        parents = {c: i for i, n in enumerate(gltf.nodes or []) for c in n.children or []}
        return parents.get(root)
    return root


class _SkinJob:
    """Global transforms of the nodes a skin needs, for any run of samples."""

    def __init__(self, doc, skin: int, parents: list, paths: list, times, method: str, baked: dict, origins: dict,
                 space: str, block: int):
        gltf = doc.gltf
        s = gltf.skins[skin]
        self.joints = list(s.joints or [])
        if not self.joints:
            raise doc.error("expected a skin with joints, got none", f"/skins/{skin}/joints")
        bad = [j for j in self.joints if not 0 <= j < len(gltf.nodes or [])]
        if bad:
            raise doc.error(f"expected node indices below {len(gltf.nodes or [])}, got {bad[0]}", f"/skins/{skin}/joints")
        if s.inverseBindMatrices is None:
            self.ibm = np.tile(np.eye(4), (len(self.joints), 1, 1))
        else:
            m = doc.accessor(s.inverseBindMatrices)
            if m.shape != (len(self.joints), 16):
                raise doc.error(f"expected {len(self.joints)} MAT4 inverse bind matrices, got {m.shape[0]} x {m.shape[1]}",
                                f"/accessors/{s.inverseBindMatrices}")
            self.ibm = np.swapaxes(m.reshape(-1, 4, 4), -1, -2)  # column-major storage
        self.space_node = skel_node(gltf, skin) if space == "skel" else None
        self.parents, self.times, self.method, self.block = parents, times, method, block
        self.rest = {n: _rest_matrix(gltf.nodes[n]) for n in range(len(gltf.nodes or []))}
        self.tracks = {n: baked.get((paths[n], None)) for n in range(len(paths))}
        self.origins = origins
        self.paths = paths
        self.matrices = Windowed(self._matrices, len(times))

    def _local(self, node: int, times, ss: slice) -> np.ndarray:
        if self.method == "source" and node in self.origins:
            return matrix_from_trs(*self.origins[node].evaluate(times))
        track = self.tracks.get(node)
        if track is not None:
            return matrix_from_trs(track.translation[ss], track.rotation[ss], track.scale[ss])
        return np.broadcast_to(self.rest[node], (len(times), 4, 4))

    def _global(self, node: int | None, ss: slice, memo: dict) -> np.ndarray:
        times = self.times[ss]
        if node is None:
            return np.broadcast_to(np.eye(4), (len(times), 4, 4))
        start = node
        if node not in memo:
            chain = []
            while node is not None and node not in memo:  # walk up to a known ancestor (or the root)
                chain.append(node)
                node = self.parents[node]
            above = memo[node] if node is not None else None
            for n in reversed(chain):
                local = self._local(n, times, ss)
                above = memo[n] = local if above is None else above @ local
        return memo[start]

    def _matrices(self, ss: slice) -> np.ndarray:
        """Joint matrices (len, J, 4, 4) in the bake's space: ``space⁻¹ · globalTransform(joint_j) · IBM_j``."""
        memo: dict = {}
        joint = np.stack([self._global(j, ss, memo) for j in self.joints], axis=1) @ self.ibm
        if self.space_node is None:
            return joint
        return np.linalg.inv(self._global(self.space_node, ss, memo))[:, None] @ joint

    def points(self, mesh: GltfSkinnedMesh, blend):
        return lambda ss: blend(mesh.points, mesh.joint_indices, mesh.weights, self.matrices(ss), block=self.block)

    def normals(self, mesh: GltfSkinnedMesh, blend):
        """``unit(blend(jointMatrix_j⁻ᵀ, n))``: normals by the joints' inverse transposes (as for USD)."""
        return lambda ss: unit(blend(mesh.normals, mesh.joint_indices, mesh.weights,
                                     inverse_transpose(self.matrices(ss)), block=self.block))


def bake_gltf_skinning(path, *, method: str = "slerp", skinning: str = "source", block: int = DEFAULT_BLOCK,
                       space: str = "world", label: str | None = None, progress=None, animation=None,
                       tcps: float = 24.0, **sampling) -> SkinBake:
    """Prepare the skinning of every skinned mesh primitive of a glTF file at the sample times.

    Parameters
    ----------
    path : str
    method : str
        A key of :data:`keybake.methods.METHODS`, or ``"source"`` (the
        glTF samplers as the specification plays them).
    skinning : {"source", "dqs", "lbs"}
        ``source`` and ``lbs``: the specification's linear blend; ``dqs``: keybake's DQS.
    block : int
        (sample, vertex) pairs per block.
    space : {"world", "skel"}
        World (the scene root's space, the specification's result) or the
        skeleton's (:func:`skel_node`).
    animation, tcps
        As for :func:`keybake.formats.gltf.read.read_gltf`.
    **sampling
        As for :func:`keybake.resample`.

    Returns
    -------
    SkinBake
        ``space`` "world" or "skel"; every prim carries its faces.
    """
    expect_choice(skinning, SKINNING_CHOICES, "skinning")
    expect_choice(space, GLTF_SPACES, "space", context=" for a glTF input")
    path = str(path)
    file = label or path
    doc = load_document(path, file)
    paths, parents = node_names(doc.gltf, file)
    meshes = read_skinned_meshes(doc, paths)
    if not meshes:
        raise KeybakeError("expected a node with a mesh and a skin (JOINTS_0, WEIGHTS_0), got none", file=file)
    anim = read_gltf(path, label=label, animation=animation, tcps=tcps)
    needed = _ancestry(doc.gltf, parents, {m.skin for m in meshes})
    anim = anim.replace(tracks=[t for t in anim.tracks if t.name in {paths[n] for n in needed}])
    try:
        times, baked = sample_times(anim, method, sampling)
    except KeybakeError as err:
        raise err.with_context(file=file)
    by_name = {t.name: t for t in anim.tracks}
    origins = {n: by_name[paths[n]].origin for n in needed if paths[n] in by_name}
    bake = SkinBake(animation=anim, times=times, space=space, block=block, progress=progress)
    jobs = {}
    for mesh in meshes:
        if mesh.skin not in jobs:
            jobs[mesh.skin] = _SkinJob(doc, mesh.skin, parents, paths, times, method, baked, origins, space, block)
        job, blend = jobs[mesh.skin], _BLEND[skinning]
        bake.add(SkinPrim(path=mesh.path, vertices=len(mesh.points), points=job.points(mesh, blend),
                          normals=job.normals(mesh, blend) if mesh.normals is not None else None,
                          faces=mesh.faces, skinning="dqs" if skinning == "dqs" else "lbs"))
    return bake


def _ancestry(gltf, parents: list, skins: set) -> set:
    """The skins' joints and skeleton roots, with every ancestor: the nodes whose motion moves the points."""
    out = set()
    for s in skins:
        skin = gltf.skins[s]
        for node in [*(skin.joints or []), *([] if skin.skeleton is None else [skin.skeleton])]:
            while node is not None and node not in out:
                out.add(node)
                node = parents[node]
    return out
