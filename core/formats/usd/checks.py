"""What the USD reader checks about a prim's xformOps before trusting them.

* :func:`vet_ops` -- every op in ``xformOpOrder`` has a known type and an
  attribute of a value type that op accepts, else a KeybakeError naming
  FILE, the prim and the op (OpenUSD itself would post a coding error and
  use identity).
* :func:`animated_times` -- the union of the ops' time samples and spline
  knot times (``Ts``; layer offsets applied by ``UsdAttribute.GetSpline``),
  plus a description of the splines for ``Track.source``.
* :func:`euler_signs` -- authored rotate-op angles may stand for the
  track's rotation only when the ops around the rotate op leave its
  rotation alone: before it only translations and scales uniform in
  magnitude, after it only translations and scales.  A mirror before the
  rotate op (``translate, scale x=-1, rotateY``, testHWFaceCulling) turns
  ``Ry(a)`` into ``Ry(-a)``: the angles are kept with that sign.

OpenUSD value types are checked by their ``Sdf`` type names.
"""
from __future__ import annotations

import numpy as np

from ...errors import KeybakeError

__all__ = ["vet_ops", "animated_times", "euler_signs", "op_type_of", "OP_VALUE_TYPES"]

_VEC3 = ("double3", "float3", "half3")
_SCALAR = ("double", "float", "half")
#: Op type -> the Sdf value types OpenUSD evaluates for it.
OP_VALUE_TYPES = {
    **{t: _VEC3 for t in ("translate", "scale", "rotateXYZ", "rotateXZY", "rotateYXZ", "rotateYZX", "rotateZXY",
                          "rotateZYX")},
    **{t: _SCALAR for t in ("translateX", "translateY", "translateZ", "scaleX", "scaleY", "scaleZ",
                            "rotateX", "rotateY", "rotateZ")},
    "orient": ("quatd", "quatf", "quath"),
    "transform": ("matrix4d",),
}
_PREFIX = "xformOp:"
_INVERT = "!invert!"
_RESET = "!resetXformStack!"


def op_type_of(name: str) -> str:
    """``"rotateZ"`` of ``"!invert!xformOp:rotateZ:spin"``."""
    if name.startswith(_INVERT):
        name = name[len(_INVERT):]
    parts = name.split(":")
    return parts[1] if len(parts) > 1 and parts[0] + ":" == _PREFIX else ""


def vet_ops(prim, *, file: str) -> None:
    """Refuse ops OpenUSD cannot evaluate.

    An op named in ``xformOpOrder`` without an attribute is left alone:
    OpenUSD skips it and posts a diagnostic, which the reader passes on.

    Raises
    ------
    KeybakeError
        An op of an unknown type (``xformOp:bogus``) or whose attribute has
        a value type the op does not take (``float2 xformOp:translate``).
    """
    order_attr = prim.GetAttribute("xformOpOrder")
    order = order_attr.Get() if order_attr else None
    path = str(prim.GetPath())
    for token in list(order or []):
        name = str(token)
        if name == _RESET:
            continue
        op_type = op_type_of(name)
        where = f"{path} {name}"
        if op_type not in OP_VALUE_TYPES:
            raise KeybakeError(f"expected an xformOp type OpenUSD knows ({', '.join(OP_VALUE_TYPES)}), "
                               f"got {op_type or name!r}", file=file, where=where)
        attr = prim.GetAttribute(name[len(_INVERT):] if name.startswith(_INVERT) else name)
        if not attr:  # OpenUSD skips it, saying so in a diagnostic the reader passes on
            continue
        type_name = str(attr.GetTypeName())
        if type_name not in OP_VALUE_TYPES[op_type]:
            raise KeybakeError(f"{op_type} op: expected a value of type {', '.join(OP_VALUE_TYPES[op_type])}, "
                               f"got {type_name or 'no type'}", file=file, where=where)


def _knot_times(spline) -> np.ndarray:
    # authored knots only (inner loops are deprecated in Ts; asking about them warns)
    return np.asarray(sorted(float(k) for k in spline.GetKnots().keys()), dtype=np.float64)


def animated_times(ops):
    """Key times of a prim: its ops' time samples and spline knots.

    Returns
    -------
    times : ndarray, shape (n,)
        Sorted unique stage times (empty if nothing is animated).
    splines : list of (op name, knot count)
    """
    found, splines = [], []
    for op in ops:
        attr = op.GetAttr()
        found.append(np.asarray(op.GetTimeSamples(), dtype=np.float64))
        if attr.HasSpline():
            knots = _knot_times(attr.GetSpline())
            if knots.size:
                found.append(knots)
                splines.append((op.GetOpName(), int(knots.size)))
    times = np.unique(np.concatenate(found)) if found else np.zeros(0)
    return times, splines


def _key_values(op, times, values):
    """``op``'s values (n, width) at ``times``, or None if blocked at a key (``values``: the reader's, else read here)."""
    if values is not None:
        got = values[op.GetOpName()]
        return got.values if got.present.all() else None
    read = [op.Get(t) for t in times]
    return None if any(v is None for v in read) else np.asarray(read, dtype=np.float64).reshape(len(read), -1)


def _mirror_signs(op, times, values=None):
    """(n, 3) signs of a scale op that is uniform in magnitude (c·F, F = diag(±1)) at ``times``, else None."""
    arr = _key_values(op, times, values)
    if arr is None:
        return None
    if arr.shape[1] != 3:
        return None
    mag = np.abs(arr)
    if not (np.all(np.ptp(mag, axis=1) <= 1e-12 * mag.max(axis=1)) and np.all(mag[:, 0] > 0)):
        return None
    return np.sign(arr)


def euler_signs(ops, rot_op, times, values=None):
    """Per-key factors (n, 3) that turn ``rot_op``'s authored angles into the prim's own rotation, or None.

    A scale ``c·F`` (F = diag(±1)) before the rotate op commutes with it up
    to conjugation: ``F·R_k(a)·F = R_k(det F · F_kk · a)``, so the angles
    about each axis k are multiplied by ``det F · F_kk`` and the mirror moves
    into the scale.  Anything else before it (another rotation, a
    non-uniform scale, a matrix) or a value block at a key: None.  After it
    only translations and scales may follow.  ``values`` {op name:
    ``OpValues``}: the ops' values at ``times`` already read (else read here).
    """
    index = next(i for i, op in enumerate(ops) if op.GetOpName() == rot_op.GetOpName())
    if _key_values(rot_op, times, values) is None:
        return None  # a value block: the op contributes nothing there
    signs = np.ones((len(times), 3))
    for op in ops[:index]:
        kind = op_type_of(op.GetOpName())
        if kind.startswith("translate"):
            continue
        f = _mirror_signs(op, times, values) if kind == "scale" else None
        if f is None:
            return None
        signs *= f
    if not all(op_type_of(op.GetOpName()).startswith(("translate", "scale")) for op in ops[index + 1:]):
        return None
    return np.prod(signs, axis=1, keepdims=True) * signs
