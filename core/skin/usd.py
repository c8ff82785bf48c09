"""UsdSkel bindings: which meshes a skeleton deforms, and the skeleton's joint transforms.

Everything UsdSkel defines is read through its own queries (``UsdSkel.Cache``,
``SkeletonQuery``, ``SkinningQuery``), so binding inheritance, ``skel:joints``
remapping, constant (rigid) influences, inherited
``primvars:skel:skinningMethod`` and weight normalisation are OpenUSD's.

Matrices here are column-vector 4×4 (keybake's convention); ``GfMatrix4d``
is row-vector, so every matrix read from USD is transposed.

Skinning (UsdSkel's definition, column-vector)::

    skel_j   = skel_parent(j) · local_j                (joint j in skeleton space)
    M_j      = skel_j · bind_j⁻¹                        (skinning matrix)
    p_skel   = blend_k(w_k, M_{j_k}) applied to (geomBind · (p + blend-shape offsets))
    p_gprim  = gprimLocalToWorld⁻¹ · skelLocalToWorld · p_skel
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from pxr import Usd, UsdGeom, UsdSkel

from ..errors import KeybakeError, warn
from .shapes import read_blend_shapes

__all__ = ["SkinnedPrim", "Rig", "find_rigs", "skel_space", "gprim_from_skel", "skel_to_world", "SKINNING_TOKENS"]

#: primvars:skel:skinningMethod token -> keybake's name (``--skinning source``).
SKINNING_TOKENS = {"classicLinear": "lbs", "dualQuaternion": "dqs"}


def _column(m) -> np.ndarray:
    """Column-vector float64 matrices (..., 4, 4) from ``GfMatrix4d`` / ``VtMatrix4dArray`` (row-vector)."""
    return np.swapaxes(np.array(m, dtype=np.float64).reshape(-1, 4, 4), -1, -2)


@dataclass
class SkinnedPrim:
    """One point-based prim a skeleton deforms.

    path : prim path; points (V, 3) rest points (the points attribute);
    joint_indices (V, K) into the skeleton's joint order (``skel:joints``
    already remapped); weights (V, K) as UsdSkel normalises them;
    geom_bind (4, 4); skinning : "lbs" or "dqs" (its skinningMethod);
    normals (N, 3) rest normals or None, normal_points (N,) the point each
    normal belongs to (``vertex`` normals: the identity; ``faceVarying``:
    ``faceVertexIndices``); normals_skipped : authored normals of another
    interpolation (not deformed, reported).  ``rigid``: a prim that is not
    point-based (a Sphere, a Cube…, necessarily bound with constant
    influences): ``points`` is then its frame — the origin and the tips of
    its unit axes — whose skinned images give its new transform, as UsdSkel
    skins such prims.  ``blend_shapes``: its
    :class:`~keybake.skin.shapes.BlendShapes` (added to the rest points
    before skinning), or None.
    """

    path: str
    points: np.ndarray
    joint_indices: np.ndarray
    weights: np.ndarray
    geom_bind: np.ndarray
    skinning: str
    normals: np.ndarray | None = None
    normal_points: np.ndarray | None = None
    normals_skipped: str | None = None
    rigid: bool = False
    blend_shapes: object | None = None


@dataclass
class Rig:
    """One bound skeleton: its joints, poses, animation source and the prims it deforms.

    joints : tokens in skeleton order; parents (J,) parent index or -1;
    bind (J, 4, 4) skeleton-space bind transforms (inverted for skinning);
    rest (J, 4, 4) local rest transforms (for joints the animation lacks);
    anim : the SkelAnimation prim path or None; anim_joint (J,) the joint's
    index in the animation's ``joints``, or -1; prims : the SkinnedPrims.
    """

    skeleton: str
    joints: list
    parents: np.ndarray
    bind: np.ndarray
    rest: np.ndarray
    anim: str | None
    anim_joint: np.ndarray
    prims: list = field(default_factory=list)
    query: object = field(default=None, repr=False)


def _skinned_prim(query, skel_joints: list, anim_query, file: str) -> SkinnedPrim | None:
    prim = query.GetPrim()
    path = str(prim.GetPath())
    rigid = not prim.IsA(UsdGeom.PointBased)
    if rigid and not prim.IsA(UsdGeom.Xformable):
        warn(f"a skinned {prim.GetTypeName()} is neither point-based nor xformable; not baked", file=file, track=path)
        return None
    if rigid:
        rest = np.vstack([np.zeros(3), np.eye(3)])  # the frame: origin, then the unit axes' tips
    else:
        rest = UsdGeom.PointBased(prim).GetPointsAttr().Get(Usd.TimeCode.EarliestTime())
    if rest is None or len(rest) == 0:
        warn("no points to skin", file=file, track=path)
        return None
    points = np.array(rest, dtype=np.float64).reshape(-1, 3)
    influences = query.ComputeVaryingJointInfluences(len(points), Usd.TimeCode.EarliestTime())
    if not influences:
        raise KeybakeError("expected jointIndices and jointWeights UsdSkel can read (one set per point or one "
                           "constant set), got none", file=file, track=path)
    k = query.GetNumInfluencesPerComponent()
    idx = np.array(influences[0], dtype=np.intp).reshape(len(points), k)
    weights = np.array(influences[1], dtype=np.float64).reshape(len(points), k)
    order = query.GetJointOrder()
    if order:  # skel:joints: the prim's own joint order, mapped onto the skeleton's
        where = {j: i for i, j in enumerate(skel_joints)}
        missing = [str(j) for j in order if str(j) not in where]
        if missing:
            raise KeybakeError(f"skel:joints: expected joints of the skeleton, got {missing[0]!r}",
                               file=file, track=path)
        local = np.array([where[str(j)] for j in order], dtype=np.intp)
        if idx.size and (idx.max() >= len(local) or idx.min() < 0):
            raise KeybakeError(f"primvars:skel:jointIndices: expected indices in [0, {len(local)}), got {idx.max()}",
                               file=file, track=path)
        idx = local[idx]
    elif idx.size and (idx.max() >= len(skel_joints) or idx.min() < 0):
        raise KeybakeError(f"primvars:skel:jointIndices: expected indices in [0, {len(skel_joints)}), "
                           f"got {idx.max()}", file=file, track=path)
    method = str(query.GetSkinningMethod())
    if method not in SKINNING_TOKENS:
        raise KeybakeError(f"primvars:skel:skinningMethod: expected classicLinear or dualQuaternion, got {method!r}",
                           file=file, track=path)
    shapes = None
    if query.HasBlendShapes():
        if rigid:
            warn("blend shapes on a prim that is not point-based are not applied", file=file, track=path)
        else:
            shapes = read_blend_shapes(query, anim_query, prim, len(points), file)
    normals = {} if rigid else _normals(prim, len(points))
    if shapes is not None and shapes.has_normal_offsets and "normals" in normals and not np.array_equal(
            normals["normal_points"], np.arange(len(points))):
        warn("blend shapes' normalOffsets apply to vertex normals only: these normals are skinned without them",
             file=file, track=path)
    return SkinnedPrim(path=path, points=points, joint_indices=idx, weights=weights,
                       geom_bind=_column(query.GetGeomBindTransform(Usd.TimeCode.EarliestTime()))[0],
                       skinning=SKINNING_TOKENS[method], rigid=rigid, blend_shapes=shapes, **normals)


def _normals(prim, n_points: int) -> dict:
    """The rest normals UsdSkel deforms (``vertex`` or ``faceVarying`` ``normals``), and the point of each."""
    geom = UsdGeom.PointBased(prim)
    attr = geom.GetNormalsAttr()
    if not attr or not attr.HasAuthoredValue():
        return {}
    value = attr.Get(Usd.TimeCode.EarliestTime())
    normals = np.array(value if value is not None else [], dtype=np.float64).reshape(-1, 3)
    interpolation = str(geom.GetNormalsInterpolation())
    if interpolation == UsdGeom.Tokens.vertex and len(normals) == n_points:
        return dict(normals=normals, normal_points=np.arange(n_points))
    if interpolation == UsdGeom.Tokens.faceVarying and prim.IsA(UsdGeom.Mesh):
        fvi = np.array(UsdGeom.Mesh(prim).GetFaceVertexIndicesAttr().Get() or [], dtype=np.intp)
        if len(fvi) == len(normals) and (not fvi.size or (fvi.min() >= 0 and fvi.max() < n_points)):
            return dict(normals=normals, normal_points=fvi)
    return dict(normals_skipped=f"{interpolation} normals ({len(normals)} for {n_points} points)")


def _rig(cache, binding, file: str) -> Rig:
    skel = binding.GetSkeleton()
    query = cache.GetSkelQuery(skel)
    joints = [str(j) for j in query.GetJointOrder()]
    skel_path = str(skel.GetPrim().GetPath())
    if not query.HasBindPose():
        raise KeybakeError("expected bindTransforms (one per joint), got none or the wrong count",
                           file=file, track=skel_path)
    bind = _column(skel.GetBindTransformsAttr().Get())
    rest_value = skel.GetRestTransformsAttr().Get()
    rest = _column(rest_value) if rest_value is not None and len(rest_value) == len(joints) else None
    anim_query = query.GetAnimQuery()
    anim, anim_joint = None, np.full(len(joints), -1, dtype=np.intp)
    if anim_query:
        anim = str(anim_query.GetPrim().GetPath())
        anim_joints = {str(j): i for i, j in enumerate(anim_query.GetJointOrder())}
        anim_joint = np.array([anim_joints.get(j, -1) for j in joints], dtype=np.intp)
    if rest is None and np.any(anim_joint < 0):
        raise KeybakeError("expected restTransforms for the joints the animation does not drive, got none",
                           file=file, track=skel_path)
    rig = Rig(skeleton=skel_path, joints=joints, parents=np.array(query.GetTopology().GetParentIndices(), np.intp),
              bind=bind, rest=rest if rest is not None else np.tile(np.eye(4), (len(joints), 1, 1)),
              anim=anim, anim_joint=anim_joint, query=query)
    for target in binding.GetSkinningTargets():
        prim = _skinned_prim(target, joints, anim_query, file)
        if prim is not None:
            rig.prims.append(prim)
    return rig


def find_rigs(stage: Usd.Stage, file: str) -> list:
    """Every skeleton binding under every SkelRoot of ``stage`` (instance proxies excluded: not writable)."""
    cache = UsdSkel.Cache()
    rigs = []
    for prim in stage.Traverse():
        if not prim.IsA(UsdSkel.Root):
            continue
        root = UsdSkel.Root(prim)
        cache.Populate(root, Usd.PrimDefaultPredicate)
        for binding in cache.ComputeSkelBindings(root, Usd.PrimDefaultPredicate):
            rig = _rig(cache, binding, file)
            if rig.prims:
                rigs.append(rig)
    return rigs


def skel_space(rig: Rig, local: np.ndarray) -> np.ndarray:
    """Skeleton-space joint transforms (S, J, 4, 4) from local ones (S, J, 4, 4).

    Joints are ordered parents first (UsdSkel requires it), so one pass over
    the joints — each a product over all samples at once — composes them.
    """
    out = np.empty_like(local)
    for j, parent in enumerate(rig.parents):
        out[:, j] = local[:, j] if parent < 0 else out[:, parent] @ local[:, j]
    return out


def gprim_from_skel(stage: Usd.Stage, skeleton: str, prim: str, times, *, parent: bool = False) -> np.ndarray:
    """``gprimLocalToWorld⁻¹ · skelLocalToWorld`` (S, 4, 4) at ``times``, as UsdGeom composes them.

    ``parent=True``: ``gprimParentToWorld⁻¹ · skelLocalToWorld`` instead (the
    space of a rigid prim's new local transform).  Evaluated once when
    neither prim's transform can vary over time.
    """
    skel_prim, gprim = stage.GetPrimAtPath(skeleton), stage.GetPrimAtPath(prim)
    varying = any(_might_vary(p) for p in (skel_prim, gprim))
    at = list(times) if varying else [times[0]] if len(times) else []
    mats = []
    for t in at:
        cache = UsdGeom.XformCache(Usd.TimeCode(float(t)))
        space = cache.GetParentToWorldTransform(gprim) if parent else cache.GetLocalToWorldTransform(gprim)
        mats.append(np.linalg.solve(_column(space)[0], _column(cache.GetLocalToWorldTransform(skel_prim))[0]))
    out = np.array(mats).reshape(-1, 4, 4)
    return out if varying else np.broadcast_to(out, (len(times), 4, 4))


def skel_to_world(stage: Usd.Stage, skeleton: str, times) -> np.ndarray:
    """``skelLocalToWorld`` (S, 4, 4) at ``times``, as UsdGeom composes it (once when it cannot vary)."""
    skel_prim = stage.GetPrimAtPath(skeleton)
    varying = _might_vary(skel_prim)
    at = list(times) if varying else [times[0]] if len(times) else []
    out = np.array([_column(UsdGeom.XformCache(Usd.TimeCode(float(t))).GetLocalToWorldTransform(skel_prim))[0]
                    for t in at]).reshape(-1, 4, 4)
    return out if varying else np.broadcast_to(out, (len(times), 4, 4))


def _might_vary(prim) -> bool:
    while prim and prim.GetPath() != prim.GetStage().GetPseudoRoot().GetPath():
        if prim.IsA(UsdGeom.Xformable) and UsdGeom.Xformable(prim).TransformMightBeTimeVarying():
            return True
        prim = prim.GetParent()
    return False
