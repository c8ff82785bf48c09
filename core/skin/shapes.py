"""UsdSkel blend shapes: the offsets added to a prim's rest points before skinning.

Read through UsdSkel's own queries, so the definitions are OpenUSD's: the
prim's ``skel:blendShapes`` order mapped from the SkelAnimation's
``blendShapes`` (``SkinningQuery.GetBlendShapeMapper``; shapes the
animation does not drive weigh 0), ``skel:blendShapeTargets``, sparse
``pointIndices`` and inbetweens (``BlendShapeQuery``: a weight between two
inbetweens' weights interpolates linearly between their offsets, the
primary shape sitting at weight 1 and an implicit null shape at 0)::

    p_v(t) = rest_v + Σ_i w_i(t) · offset_{i, v}      (i over the sub-shapes)

The weights ``w(t)`` are UsdSkel's (``AnimQuery.ComputeBlendShapeWeights``:
linear between the authored samples, held outside them) for every
``--method``: they are scalars, which every method would interpolate
linearly anyway between two keys, and BakeSkinning applies them so.
``normalOffsets`` (of the primary shapes and the inbetweens) are added to
``vertex`` normals the same way, before the normals are skinned, as
BakeSkinning does; a prim with normals of another interpolation keeps its
normals without them (reported).
"""
from __future__ import annotations

import numpy as np
from pxr import Usd, UsdSkel

from ..errors import warn

__all__ = ["BlendShapes", "read_blend_shapes"]


class BlendShapes:
    """One prim's blend shapes, evaluated for any run of sample times.

    Parameters
    ----------
    query : UsdSkel.BlendShapeQuery
    mapper : UsdSkel.AnimMapper
        Animation order -> the prim's order.
    anim : UsdSkel.AnimQuery or None
        None: no animation drives the weights (every shape weighs 0).
    count : int
        Points of the prim.
    """

    def __init__(self, query, mapper, anim, count: int):
        self.query, self.mapper, self.anim, self.count = query, mapper, anim, count
        indices = [np.asarray(i, dtype=np.intp) for i in query.ComputeBlendShapePointIndices()]
        offsets = [np.asarray(o, dtype=np.float64).reshape(-1, 3) for o in query.ComputeSubShapePointOffsets()]
        #: per sub-shape: (point indices or None for every point, offsets (n, 3))
        self.sub_shapes = []
        #: per sub-shape: normal offsets (n, 3), empty when it has none
        self.normal_offsets = []
        for k, off in enumerate(offsets):
            shape = query.GetBlendShapeIndex(k)
            points = indices[shape] if len(indices[shape]) else None
            self.sub_shapes.append((points, off))
            self.normal_offsets.append(self._normal_offsets(k, shape, len(off)))

    def _normal_offsets(self, k: int, shape: int, n: int) -> np.ndarray:
        """Sub-shape k's normal offsets: its inbetween's, the primary shape's, or none (the null shape)."""
        inbetween = self.query.GetInbetween(k)
        if inbetween:
            value = inbetween.GetNormalOffsets()
        elif n:
            value = self.query.GetBlendShape(shape).GetNormalOffsetsAttr().Get()
        else:
            value = None
        out = np.asarray(value if value is not None else [], dtype=np.float64).reshape(-1, 3)
        return out if len(out) == n else np.zeros((0, 3))

    @property
    def has_normal_offsets(self) -> bool:
        return any(len(o) for o in self.normal_offsets)

    def weights(self, times) -> np.ndarray:
        """(S, sub-shapes) weights at ``times`` (one UsdSkel call per sample: small arrays)."""
        out = np.zeros((len(times), len(self.sub_shapes)))
        if self.anim is None:
            return out
        for s, t in enumerate(times):
            shape_weights = self.mapper.Remap(self.anim.ComputeBlendShapeWeights(Usd.TimeCode(float(t))))
            sub_w, _shapes, sub_idx = self.query.ComputeSubShapeWeights(shape_weights)
            np.add.at(out[s], np.asarray(sub_idx, dtype=np.intp), np.asarray(sub_w, dtype=np.float64))
        return out

    def apply(self, rest: np.ndarray, times, normals: bool = False) -> np.ndarray:
        """(S, V, 3) rest points (or ``vertex`` normals) with the shapes' offsets at ``times`` added.

        A loop over the sub-shapes, not the samples.
        """
        w = self.weights(times)
        out = np.broadcast_to(rest, (len(times),) + rest.shape).copy()
        for k, (points, off) in enumerate(self.sub_shapes):
            if normals:
                off = self.normal_offsets[k]
            if not off.size or not np.any(w[:, k]):
                continue
            if points is None:
                out += w[:, k, None, None] * off[None]
            else:
                out[:, points] += w[:, k, None, None] * off[None]
        return out


def read_blend_shapes(skinning_query, anim_query, prim, n_points: int, file: str) -> BlendShapes | None:
    """The prim's :class:`BlendShapes`, or None when it has none UsdSkel can apply (reported)."""
    if not skinning_query.HasBlendShapes():
        return None
    path = str(prim.GetPath())
    query = UsdSkel.BlendShapeQuery(UsdSkel.BindingAPI(prim))
    if not query.GetNumBlendShapes():
        warn("skel:blendShapes without valid skel:blendShapeTargets: not applied", file=file, track=path)
        return None
    for i in range(query.GetNumBlendShapes()):
        shape = query.GetBlendShape(i)
        indices = shape.GetPointIndicesAttr().Get()
        if not shape.ValidatePointIndices(indices or [], n_points)[0]:
            warn(f"blend shape {shape.GetPath()}: pointIndices out of range; blend shapes not applied",
                 file=file, track=path)
            return None
    mapper = skinning_query.GetBlendShapeMapper()
    anim = anim_query if anim_query and anim_query.GetBlendShapeOrder() else None
    return BlendShapes(query, mapper, anim, n_points)
