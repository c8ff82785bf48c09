"""Which xformOps a baked prim gets: names, value types, values, and which are constant.

Precision (the ``precision`` writer option)
-------------------------------------------
``source`` (default)
    Each op is written in the value type of the source attribute it replaces
    (Maya's double3 translate + quatf orient + float3 scale stay so, under
    their own names).  An op the source lacks takes the precision of the
    source's op for the same channel (a float3 ``rotateXYZ`` gives a quatf
    ``orient``), else of the prim's other ops, else double (JSON input).
    When a value does not fit that type (a float overflows beyond 3.4e38, a
    tiny non-zero scale would round to 0), that op is **widened** to double.
``double`` / ``float``
    Every op in that type; a value a float cannot hold is refused (a
    KeybakeError naming the track, channel, time and value).

A ``transform`` op is always ``matrix4d``.  An op keeps the source's name
unless the source already has an attribute of that name with another type
(USD would then report a type conflict across layers): it is then named
``<op>:keybake``, or ``<op>:keybake2`` … if that name is taken with another
type too.

Euler ops (``usd_ops="euler"``)
-------------------------------
Authored angles (``Track.euler``) are written only when they reproduce the
track's rotation; otherwise the angles are derived from the quaternions and
filtered (:func:`keybake.euler.euler_from_quat_filtered`: each key takes the
equivalent triple nearest the previous one), so USD's linear interpolation
of the angles between samples follows the rotation without 180° jumps.

Sparse writing (``sparse``)
---------------------------
A channel constant within ``constant_tol`` (:func:`.values.is_constant`) is
marked ``constant`` and written once; an op whose constant value is the
identity and whose channel the source prim has no op for is left out.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pxr import UsdGeom

from ...errors import KeybakeError
from ...euler import euler_from_quat_filtered, quat_from_euler
from ...matrix import matrix_from_trs
from ...model import EULER_ORDERS
from ...quaternion import quat_angle
from .values import first_unwritable, is_constant, refusal

__all__ = ["Op", "xform_ops", "OP_SUFFIX", "PRECISION_OF_TYPE"]

#: Suffix for our ops where the source has an attribute of the same name and another type.
OP_SUFFIX = "keybake"
_TYPE_OF = {
    "vec": {"double": "double3", "float": "float3", "half": "half3"},
    "quat": {"double": "quatd", "float": "quatf", "half": "quath"},
    "scalar": {"double": "double", "float": "float", "half": "half"},
    "matrix": {"double": "matrix4d"},
}
PRECISION_OF_TYPE = {t: p for table in _TYPE_OF.values() for p, t in table.items()}
_WIDER = {"half": 0, "float": 1, "double": 2}
#: Authored Euler angles are kept if they reproduce the rotation to this angle (radians).
_EULER_AGREE = 1e-6
_AXIS_SLOT = {"X": 0, "Y": 1, "Z": 2}


@dataclass
class Op:
    """One op to write: attribute ``name`` of ``type_name``, ``values`` (n, …) in ``precision``."""

    name: str
    type_name: str
    precision: str
    values: np.ndarray
    constant: bool = False


def _channel_of(op_type: str) -> str:
    if op_type.startswith("rotate") or op_type == "orient":
        return "rotation"
    return {"translate": "translation", "scale": "scale", "transform": "transform"}.get(op_type, "")


class _Source:
    """What the source prim tells the writer: attribute types, op channels, resetXformStack."""

    def __init__(self, prim):
        self.prim = prim
        self.channels: dict = {}  # channel -> precision of its first source op
        self.widest = None
        self.reset = False
        xf = UsdGeom.Xformable(prim) if prim is not None else None
        if not xf:
            return
        self.reset = bool(xf.GetResetXformStack())
        for op in xf.GetOrderedXformOps():
            p = PRECISION_OF_TYPE.get(str(op.GetAttr().GetTypeName()))
            channel = _channel_of(str(UsdGeom.XformOp.GetOpTypeToken(op.GetOpType())))
            self.channels.setdefault(channel, p)
            if p and (self.widest is None or _WIDER[p] > _WIDER[self.widest]):
                self.widest = p

    def types_of(self, name: str) -> list:
        """Every type any layer gives attribute ``name`` on this prim, strongest first."""
        if self.prim is None:
            return []
        attr = self.prim.GetAttribute(name)
        if not attr:
            return []
        types = [str(attr.GetTypeName())] if attr.GetTypeName() else []
        types += [str(spec.typeName) for spec in attr.GetPropertyStack() if spec.typeName]
        return list(dict.fromkeys(types))

    def precision_for(self, base: str, kind: str, channel: str) -> str:
        for t in self.types_of(base):
            if t in _TYPE_OF[kind].values():
                return PRECISION_OF_TYPE[t]
        p = self.channels.get(channel) or self.widest or "double"
        # a quath cannot carry what half angles (or halves elsewhere) do: OpenUSD evaluates an orient through its
        # real part, and a half real part is 1 for every rotation below 2.5 degrees (robust's fuzz find)
        return "float" if kind == "quat" and p == "half" else p

    def has_channel(self, channel: str) -> bool:
        return channel in self.channels

    def name_for(self, base: str, type_name: str) -> str:
        """``base`` unless some layer types it differently; else the first free ``base:keybake[N]``."""
        for k in range(1, 1000):
            name = base if k == 1 else f"{base}:{OP_SUFFIX}" + ("" if k == 2 else str(k - 1))
            if set(self.types_of(name)) <= {type_name}:
                return name
        raise KeybakeError(f"expected a free attribute name for {base}, got {base}:{OP_SUFFIX}1..998 all taken")


def euler_angles(track) -> tuple:
    """(degrees (n, 3) listed x, y, z, order) to write for ``track``'s rotation."""
    if track.euler is not None and track.euler_order:
        q = quat_from_euler(track.euler, track.euler_order)
        if np.max(quat_angle(q, track.rotation)) <= _EULER_AGREE:
            return np.asarray(track.euler), track.euler_order
    order = track.euler_order if track.euler_order in EULER_ORDERS else "XYZ"
    return euler_from_quat_filtered(track.rotation, order), order


def _identity(channel: str, values: np.ndarray) -> bool:
    v0 = values[0].reshape(-1)
    if channel == "rotation" and v0.size == 4:
        return bool(np.allclose(np.abs(v0), [1, 0, 0, 0], rtol=0, atol=1e-12))
    ident = {"translation": 0.0, "rotation": 0.0, "scale": 1.0}.get(channel)
    if ident is None:  # a 4x4 matrix
        return bool(np.allclose(v0, np.eye(4).reshape(-1), rtol=0, atol=1e-12))
    return bool(np.allclose(v0, ident, rtol=0, atol=1e-12))


def _planned(track, source: _Source, base, kind, channel, values, precision, sparse, tol, may_omit=True):
    """The :class:`Op` for one channel (None when sparse leaves out an identity the source lacks)."""
    forced = precision != "source"
    p = "double" if kind == "matrix" else (precision if forced else source.precision_for(base, kind, channel))
    scale = channel == "scale"
    found = first_unwritable(values, p, nonzero=scale)
    if found is not None and p != "double" and not forced:
        p, found = "double", first_unwritable(values, "double", nonzero=scale)
    if found is not None:
        widen = "precision double holds it" if p != "double" else None
        raise refusal(found, track=track.label, channel=channel, times=track.times, widen=widen)
    constant = sparse and is_constant(values, tol)
    if may_omit and constant and _identity(channel, values) and not source.has_channel(channel):
        return None
    type_name = _TYPE_OF[kind][p]
    return Op(source.name_for(base, type_name), type_name, p, values, constant)


def xform_ops(track, ops: str, precision: str, src_prim, *, sparse: bool = False, tol: float = 1e-12):
    """The ops for one transform track, in xformOpOrder order, and whether to reset the stack.

    Returns
    -------
    ops : list of Op
    reset : bool
        The source prim resets the xform stack (kept).
    """
    for channel in ("translation", "rotation", "scale"):  # before any maths runs on them
        found = first_unwritable(getattr(track, channel), "double")
        if found is not None:
            raise refusal(found, track=track.label, channel=channel, times=track.times)
    source = _Source(src_prim)
    plan = []
    if ops == "matrix":
        m = np.swapaxes(matrix_from_trs(track.translation, track.rotation, track.scale), 1, 2)  # row-vector
        plan.append(("xformOp:transform", "matrix", "transform", m))
    else:
        plan.append(("xformOp:translate", "vec", "translation", track.translation))
        if ops == "trs":
            plan.append(("xformOp:orient", "quat", "rotation", track.rotation))
        else:
            deg, order = euler_angles(track)
            if order in _AXIS_SLOT:
                plan.append((f"xformOp:rotate{order}", "scalar", "rotation", deg[:, _AXIS_SLOT[order]]))
            else:
                plan.append((f"xformOp:rotate{order}", "vec", "rotation", deg))
        plan.append(("xformOp:scale", "vec", "scale", track.scale))
    out = [op for op in (_planned(track, source, *step, precision, sparse, tol) for step in plan) if op is not None]
    if not out:  # an identity prim keeps one op, so it still reads back as a track
        out = [_planned(track, source, *plan[0], precision, sparse, tol, may_omit=False)]
    return out, source.reset
