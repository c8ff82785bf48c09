"""``source``: every sample exactly as the source itself plays it.

A track whose reader set ``Track.origin`` (USD: OpenUSD's
``GetLocalTransformation`` / ``UsdSkel.AnimQuery`` at each sample time, see
:mod:`keybake.formats.usd.origin`) is evaluated by it, so time samples,
splines, value clips, layer offsets, value blocks, several rotate ops,
mirrors and pivots play as in OpenUSD.  A track without an origin (JSON,
whose keys define no interpolation of their own) is slerped.

Samples are evaluated at the query's time after extrapolation (``hold``
clamps to the track's key range, where OpenUSD holds time samples too; a
spline's own sloped or looping extrapolation beyond its knots is therefore
not followed).

Cost: an xformable prim's ops are evaluated in bulk (:mod:`keybake.formats.usd.stack`:
OpenUSD's own lerp / slerp / held rule applied to the double and float samples
the reader already read, ``UsdAttribute.Get`` per sample for splines, quatf and
half samples, scaled layer offsets, clips and blocks, the matrices composed bit for bit as
``GetLocalTransformation`` composes them); a stack it does not compose (an
inverted ``transform`` op) costs one OpenUSD call per sample, as a
SkelAnimation does (one per sample for all its joints).
"""
from __future__ import annotations

import dataclasses

import numpy as np

from .base import Method, Query

__all__ = ["Source"]


def _subset(query: Query, rows: np.ndarray) -> Query:
    return Query(**{f.name: getattr(query, f.name)[rows] for f in dataclasses.fields(Query)})


class Source(Method):
    """The source's own evaluation (``Track.origin``); slerp for tracks without one."""

    name = "source"
    summary = "Exactly as the source plays it (OpenUSD's own evaluation; slerp for JSON)."
    # origins decompose OpenUSD's matrices: finite unit quaternions, but a
    # scale may pass through zero (a mirror flip), so baked tracks are checked
    trusted = False

    def prepare(self, keys):
        from . import get_method

        slerp = get_method("slerp")
        has_origin = np.array([t.origin is not None for t in keys.tracks], dtype=bool)
        return {"slerp": slerp, "slerp_state": slerp.prepare(keys) if not has_origin.all() else None,
                "tracks": keys.tracks, "has_origin": has_origin}

    def evaluate(self, state, query, out_t, out_r, out_s, out_e=None):
        has_origin = state["has_origin"]
        if has_origin.size == 0 or len(query.u) == 0:
            return
        by_origin = has_origin[query.track]
        if not by_origin.all():
            rows = np.flatnonzero(~by_origin)
            sub = _subset(query, rows)
            t, r, s = np.empty((rows.size, 3)), np.empty((rows.size, 4)), np.empty((rows.size, 3))
            state["slerp"].evaluate(state["slerp_state"], sub, t, r, s)
            out_t[rows], out_r[rows], out_s[rows] = t, r, s
        for j in np.unique(query.track[by_origin]):
            rows = np.flatnonzero(query.track == j)
            t, r, s = state["tracks"][j].origin.evaluate(query.t[rows])
            out_t[rows], out_r[rows], out_s[rows] = t, r, s
