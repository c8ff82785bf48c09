"""Which USD op stacks OpenUSD plays between keys exactly as a keybake method does.

The fidelity check (:mod:`keybake.fidelity`) skips evaluating OpenUSD for
a track whose origin says so (``UsdXformOrigin.plays_as``); the claim is a
property test against OpenUSD's own evaluation (tests/test_fidelity_plays_as.py).
"""
from __future__ import annotations

import numpy as np
from pxr import Usd

from .stack import op_kinds

__all__ = ["plays_as_slerp"]


#: The stacks OpenUSD plays exactly as keybake's slerp method does: translate and scale lerped, orient slerped.
_SLERP_STACK = (("translate", "double3"), ("orient", "quatd"), ("scale", "double3"))


def plays_as_slerp(ops, samples: dict) -> bool:
    """Whether OpenUSD plays this prim between its keys exactly as keybake's ``slerp`` plays its track.

    True for a plain stack — a subsequence of ``translate`` (double3),
    ``orient`` (quatd), ``scale`` (double3), none inverted — on a stage with
    linear interpolation, whose ops' values :func:`op_values` read from one
    layer's samples or a default (``samples``, as the reader filled it: no
    splines, clips or value blocks), with every scale component positive.
    Then OpenUSD's local transform between keys is ``T(lerp) · R(slerp,
    GfSlerp takes the short way) · S(lerp)``; the track's keys are that
    transform at the union of the ops' sample times, where lerp and slerp of
    the finer keys retrace the same lines and great arcs.  So the fidelity
    check, which would measure rounding, need not evaluate (its proof is a
    property test against OpenUSD's evaluation).
    """
    kinds = op_kinds(ops)
    if not kinds or any(inverse for _, inverse, _, _ in kinds):
        return False
    allowed = iter(_SLERP_STACK)  # in this order, each at most once
    if not all(any((kind, type_name) == a for a in allowed) for kind, _, type_name, _ in kinds):
        return False
    if ops[0].GetAttr().GetStage().GetInterpolationType() != Usd.InterpolationTypeLinear:
        return False
    for op, (kind, _, _, _) in zip(ops, kinds):
        found = samples.get(op.GetOpName())
        if not found or found[1] is None:  # read per time (splines, clips, blocks), or no value at all
            return False
        if kind == "scale" and not np.all(found[1] > 0):
            return False
        if kind == "orient" and not _clear_short_way(found[1]):
            return False
    return True


def _clear_short_way(q) -> bool:
    """Whether every step between consecutive quaternions (k, 4) is clearly shorter one way.

    Near a half turn (``|q_i·q_i+1|`` about 0) GfSlerp's sign test and the
    sign continuity of keybake's keys (decomposed from OpenUSD's matrices)
    can fall on different sides by rounding, and the two slerps then turn
    opposite ways: such a prim is evaluated, not assumed.
    """
    q = q / np.linalg.norm(q, axis=1, keepdims=True)
    return bool(np.all(np.abs(np.einsum("ij,ij->i", q[:-1], q[1:])) > 1e-6))
