"""A prim's xformOp values read once, in bulk, and its local matrices composed with numpy.

Reading (:func:`op_values`)
---------------------------
Each op's values at all requested times in one pass.  A time-sampled op
whose samples come from one layer (``UsdResolveInfo`` says time samples, the
strongest spec with a value opinion holds them, no sample is a value block,
the samples mapped by the layer offset are the op's own ``GetTimeSamples``)
takes them from that spec's ``timeSamples`` dictionary in one call, converted
through the op's ``Vt`` array type -- 5-10x faster than ``UsdAttribute.Get``
per key.  At the sample times those are the values; between them (the
``source`` origin, or a key of another op) double and float samples are
interpolated as ``Usd_Interpolate`` does (lerp ``(1-a)·lo + a·hi`` in the
value's own precision, ``GfSlerp`` for quatd, held for a held stage or
samples within 1e-6, the first / last sample held outside).  Everything else
(splines, value clips, scaled layer offsets, blocks, quatf and half samples
between keys) is read with ``Get`` per time, still converted in bulk.
Values are float64, quaternions w first; ``samples`` lets the reader's
origin reuse what the reader read.

Composing (:func:`local_rows`)
------------------------------
``UsdGeomXformable::GetLocalTransformation`` multiplies the op matrices
from the last op to the first (``M = M_last · … · M_first``, row-vector),
skipping an adjacent ``op`` / ``!invert!op`` pair and ops whose matrix is
the identity (a blocked op contributes nothing).  :func:`local_rows` does
the same with the same floating-point operations, vectorised over keys:
rotations go through ``GfRotation``'s axis-angle (``acos`` of the real part
for ``orient``, degrees to radians, ``sincos``, a normalised quaternion,
the quaternion-to-matrix formula), three-axis rotates multiply their
per-axis 3x3 matrices in the op's order, inverses negate angles and
translations and invert scales as ``UsdGeomXformOp::GetOpTransform`` does.
``acos`` is the C library's (the one OpenUSD calls) through :mod:`math`
mapped by ``np.frompyfunc`` (~60 ns a value, boxed): numpy's vectorised
``arccos`` differs from it in the last bit for about one value in ten,
which would change baked bytes; numpy's float64 ``sin`` / ``cos`` agree.  The result equals OpenUSD's matrix
bit for bit on the property tests' random stacks; stacks with an inverted
``transform`` op (``GfMatrix4d::GetInverse``) or the single-axis
translate/scale ops return None: the caller asks OpenUSD per key.
"""
from __future__ import annotations

import math

import numpy as np
from pxr import Usd, UsdGeom, Vt

from .checks import OP_VALUE_TYPES

__all__ = ["op_values", "local_rows", "composable", "op_kinds", "OpValues"]

_VT = {"double3": Vt.Vec3dArray, "float3": Vt.Vec3fArray, "half3": Vt.Vec3hArray,
       "quatd": Vt.QuatdArray, "quatf": Vt.QuatfArray, "quath": Vt.QuathArray,
       "double": Vt.DoubleArray, "float": Vt.FloatArray, "half": Vt.HalfArray, "matrix4d": Vt.Matrix4dArray}
_WIDTH = {"double3": 3, "float3": 3, "half3": 3, "quatd": 4, "quatf": 4, "quath": 4,
          "double": 1, "float": 1, "half": 1, "matrix4d": 16}
_EULER = ("XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX")
_AXIS = {"X": 0, "Y": 1, "Z": 2}
#: Op types :func:`local_rows` composes (``transform`` only when not inverted).
_COMPOSED = {"translate", "scale", "orient", "transform", "rotateX", "rotateY", "rotateZ"} | {f"rotate{o}" for o in _EULER}
_GF_MIN_VECTOR_LENGTH = 1e-10
#: Value types interpolated here as OpenUSD does, in their own precision (quatf and half ones are read with
#: ``Get`` at each time).
_INTERPOLATED = {"double3", "quatd", "double", "matrix4d", "float3", "float"}
_acos = np.frompyfunc(math.acos, 1, 1)


class OpValues:
    """One op's values at the key times: ``values`` (n, width) float64 (quaternions w first), ``present`` (n,) bool.

    ``present`` is False where the op has no value (a value block): it
    contributes the identity there, and ``values`` holds NaN.
    """

    __slots__ = ("values", "present")

    def __init__(self, values, present):
        self.values, self.present = values, present


def _as_rows(vt_values, type_name: str) -> np.ndarray:
    arr = np.array(vt_values, dtype=np.float64).reshape(len(vt_values), _WIDTH[type_name])
    if type_name.startswith("quat"):
        arr = arr[:, [3, 0, 1, 2]]  # the numpy view of Vt.Quat*Array is x, y, z, w
    return arr


def _layer_samples(attr, type_name: str, own: list):
    """(stage times (k,), values (k, width), identity offset) of the op's one layer of samples, or None where not provable."""
    if attr.GetResolveInfo(Usd.TimeCode(float(own[0]))).GetSource() != Usd.ResolveInfoSourceTimeSamples:
        return None
    for spec, offset in attr.GetPropertyStackWithLayerOffsets():
        if spec.HasInfo("timeSamples"):
            break
        if spec.HasDefaultValue():
            return None  # a stronger default: let OpenUSD resolve it
    else:
        return None
    samples = spec.GetInfo("timeSamples")
    if not samples:
        return None
    stage_times = np.fromiter(samples.keys(), np.float64, len(samples)) * offset.scale + offset.offset
    if not np.array_equal(stage_times, np.asarray(own, dtype=np.float64)):
        return None
    try:
        rows = _as_rows(_VT[type_name](list(samples.values())), type_name)
    except (TypeError, ValueError):  # a value block among the samples
        return None
    return stage_times, rows, offset.IsIdentity()


def _samples(attr, type_name: str):
    """What :func:`op_values` keeps of an op: (sample times, rows, plain offset), (None, default row or None, True), or None."""
    if attr.HasSpline():
        return None
    own = attr.GetTimeSamples()
    if not own:
        value = attr.Get()
        return None, (None if value is None else _as_rows(_VT[type_name]([value]), type_name)), True
    return _layer_samples(attr, type_name, own)


def _per_key(attr, times: np.ndarray, type_name: str) -> OpValues:
    got = [attr.Get(Usd.TimeCode(t)) for t in times.tolist()]
    present = np.array([v is not None for v in got], dtype=bool)
    values = np.full((len(times), _WIDTH[type_name]), np.nan)
    if present.any():
        values[present] = _as_rows(_VT[type_name]([v for v in got if v is not None]), type_name)
    return OpValues(values, present)


def _slerp(alpha, q0, q1):
    """``GfSlerp(alpha, q0, q1)`` of GfQuatd rows (n, 4) w first.

    (GfQuatf's slerp takes the float ``sinf`` of a float angle, which numpy
    does not reproduce bit for bit: quatf samples are read with ``Get``.)
    """
    cos = (q0[:, 1] * q1[:, 1] + q0[:, 2] * q1[:, 2] + q0[:, 3] * q1[:, 3]) + q0[:, 0] * q1[:, 0]
    flip = cos < 0.0
    cos = np.where(flip, -cos, cos)
    apart = 1.0 - cos > 0.00001
    theta = np.where(apart, _acos(np.where(apart, cos, 1.0)).astype(np.float64), 0.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        sin = np.sin(theta)
        s0 = np.where(apart, np.sin((1.0 - alpha) * theta) / sin, 1.0 - alpha)
        s1 = np.where(apart, np.sin(alpha * theta) / sin, alpha)
    s1 = np.where(flip, -s1, s1)
    return _weighted(s0, q0, s1, q1, False)


def _weighted(s0, a, s1, b, f32: bool) -> np.ndarray:
    """``s0 * a + s1 * b`` of Gf vectors (n, k): in float for float vectors (each product rounded to float first)."""
    if f32:
        return ((s0[:, None] * a).astype(np.float32) + (s1[:, None] * b).astype(np.float32)).astype(np.float64)
    return s0[:, None] * a + s1[:, None] * b


def _interpolated(sample_times, rows, times, type_name: str, held: bool) -> np.ndarray:
    """OpenUSD's value of double or float samples at ``times`` (``Usd_Interpolate``, linear or held), in their own precision."""
    hi = np.clip(np.searchsorted(sample_times, times, side="right"), 1, len(sample_times) - 1) if len(sample_times) > 1 \
        else np.zeros(len(times), dtype=np.intp)
    lo = np.where(times >= sample_times[hi], hi, np.maximum(hi - 1, 0))  # at or past the last sample: hold it
    lo = np.where(times < sample_times[0], 0, lo)
    out = rows[lo].copy()
    lower, upper = sample_times[lo], sample_times[np.minimum(lo + 1, len(sample_times) - 1)]
    between = (times > lower) & (times < upper)
    between &= ~(np.abs(upper - lower) < 1e-6)  # GfIsClose(lower, upper, 1e-6): held
    if held or not between.any():
        return out
    i = np.flatnonzero(between)
    alpha = (times[i] - lower[i]) / (upper[i] - lower[i])
    a, b = rows[lo[i]], rows[lo[i] + 1]
    if type_name.startswith("quat"):
        out[i] = _slerp(alpha, a, b)
    elif type_name == "float":  # GfLerp<float>: the sum in double, rounded to float once
        out[i] = ((1 - alpha)[:, None] * a + alpha[:, None] * b).astype(np.float32)
    else:  # GfLerp of a Gf vector or matrix: (1 - alpha) * a + alpha * b
        out[i] = _weighted(1 - alpha, a, alpha, b, type_name == "float3")
    return out


def op_values(op, times: np.ndarray, samples: dict | None = None) -> OpValues:
    """``op``'s values at stage ``times`` (n,), read once (see the module notes).

    ``samples``: a dict kept by the caller between calls on the same open
    stage; the op's layer samples are read into it once and reused (the
    reader fills it, the track's origin evaluates from it).
    """
    attr = op.GetAttr()
    type_name = str(attr.GetTypeName())
    n = len(times)
    name = op.GetOpName()
    found = samples.get(name, False) if samples is not None else False
    if found is False:  # not read yet
        found = _samples(attr, type_name)
        if samples is not None:
            samples[name] = found
    if found is None:  # splines, clips, blocks …: OpenUSD's value at each time
        return _per_key(attr, times, type_name)
    sample_times, rows, plain_offset = found
    if sample_times is None:  # no samples: the default (or nothing), the same at every time
        if rows is None:
            return OpValues(np.full((n, _WIDTH[type_name]), np.nan), np.zeros(n, bool))
        return OpValues(np.repeat(rows, n, axis=0), np.ones(n, bool))
    if np.array_equal(sample_times, times):
        return OpValues(rows, np.ones(n, bool))
    if plain_offset and type_name in _INTERPOLATED:
        held = attr.GetStage().GetInterpolationType() == Usd.InterpolationTypeHeld
        return OpValues(_interpolated(sample_times, rows, times, type_name, held), np.ones(n, bool))
    return _per_key(attr, times, type_name)


def _op_type(op) -> str:
    return str(UsdGeom.XformOp.GetOpTypeToken(op.GetOpType()))


def op_kinds(ops) -> list:
    """(type, inverse, value type name, attribute name) of each op, asked of OpenUSD once."""
    return [(_op_type(op), op.IsInverseOp(), str(op.GetAttr().GetTypeName()), op.GetAttr().GetName()) for op in ops]


def _composable(kinds) -> bool:
    return all(kind in _COMPOSED and type_name in OP_VALUE_TYPES[kind] and not (kind == "transform" and inverse)
               for kind, inverse, type_name, _ in kinds)


def composable(ops) -> bool:
    """Whether :func:`local_rows` composes this op stack (else OpenUSD is asked per key)."""
    return _composable(op_kinds(ops))


# --- GfMatrix4d / GfRotation arithmetic, vectorised over keys -----------------------------------

def _matmul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``GfMatrix4d``/``GfMatrix3d`` product (..., k, k): each entry summed left to right, as Gf does."""
    k = a.shape[-1]
    out = a[..., :, 0, None] * b[..., None, 0, :]
    for j in range(1, k):
        out = out + a[..., :, j, None] * b[..., None, j, :]
    return out


#: Where ``_SetRotateFromQuat`` puts its diagonal, its ``2(a·b + c·r)`` and its ``2(a·b - c·r)`` entries.
_DIAG = ([0, 1, 2], [0, 1, 2])
_PLUS = ([0, 2, 1], [1, 0, 2])   # (0,1): x·y + z·r, (2,0): z·x + y·r, (1,2): y·z + x·r
_MINUS = ([1, 0, 2], [0, 2, 1])  # (1,0): x·y - z·r, (0,2): z·x - y·r, (2,1): y·z - x·r


def _quat_matrix(r, i, size: int) -> np.ndarray:
    """``_SetRotateFromQuat``: rows (n, size, size) of real parts ``r`` (n,) and imaginary parts ``i`` (n, 3).

    The nine entries ``1 - 2(y·y + z·z)``, ``2(x·y + z·r)`` … computed three at a time, each with Gf's own operations.
    """
    sq = i * i  # x·x, y·y, z·z
    products = i[:, [0, 2, 1]] * i[:, [1, 0, 2]]  # x·y, z·x, y·z
    real = i[:, [2, 1, 0]] * r[:, None]  # z·r, y·r, x·r
    m = np.zeros((len(r), size, size))
    m[:, _DIAG[0], _DIAG[1]] = 1.0 - 2.0 * (sq[:, [1, 2, 1]] + sq[:, [2, 0, 0]])
    m[:, _PLUS[0], _PLUS[1]] = 2.0 * (products + real)
    m[:, _MINUS[0], _MINUS[1]] = 2.0 * (products - real)
    if size == 4:
        m[:, 3, 3] = 1.0
    return m


def _rotation_quat(axis, degrees):
    """``GfRotation(axis, degrees).GetQuat()``: (real (n,), imaginary (n, 3)), normalised as ``GfQuatd::GetNormalized``."""
    radians = degrees * (math.pi / 180.0) / 2.0
    s, c = np.sin(radians), np.cos(radians)
    imag = axis * s[:, None]
    length = np.sqrt(c * c + (imag[:, 0] * imag[:, 0] + imag[:, 1] * imag[:, 1] + imag[:, 2] * imag[:, 2]))
    small = length < _GF_MIN_VECTOR_LENGTH
    safe = np.where(small, 1.0, length)
    real = np.where(small, 1.0, c / safe)
    imag = np.where(small[:, None], 0.0, imag * (1.0 / safe)[:, None])
    return real, imag


def _axis_rotation(slot: int, degrees, size: int) -> np.ndarray:
    axis = np.zeros((len(degrees), 3))
    axis[:, slot] = 1.0
    return _quat_matrix(*_rotation_quat(axis, degrees), size)


def _orient(q, inverse: bool) -> np.ndarray:
    """``GfMatrix4d(GfRotation(quat), 0)``: OpenUSD keeps the quaternion's axis and the angle ``2·acos(real)``."""
    imag = q[:, 1:]
    length = np.sqrt(imag[:, 0] * imag[:, 0] + imag[:, 1] * imag[:, 1] + imag[:, 2] * imag[:, 2])
    turns = length > _GF_MIN_VECTOR_LENGTH
    safe = np.where(turns, length, 1.0)
    axis = imag * (1.0 / safe)[:, None]
    dot = axis[:, 0] * axis[:, 0] + axis[:, 1] * axis[:, 1] + axis[:, 2] * axis[:, 2]
    off = ~(np.abs(dot - 1.0) <= 1e-10)  # SetAxisAngle renormalises an axis that is not unit
    if off.any():
        norm = np.sqrt(dot[off])
        axis[off] = axis[off] * (1.0 / np.where(norm > _GF_MIN_VECTOR_LENGTH, norm, _GF_MIN_VECTOR_LENGTH))[:, None]
    real = np.clip(q[:, 0], -1.0, 1.0)
    degrees = 2.0 * (_acos(real).astype(np.float64) * (180.0 / math.pi))
    degrees = np.where(turns, -degrees if inverse else degrees, 0.0)
    axis = np.where(turns[:, None], axis, np.array([1.0, 0.0, 0.0]))
    return _quat_matrix(*_rotation_quat(axis, degrees), 4)


def _euler(order: str, degrees, inverse: bool) -> np.ndarray:
    d = -degrees if inverse else degrees
    per_axis = {a: _axis_rotation(_AXIS[a], d[:, _AXIS[a]], 3) for a in "XYZ"}
    seq = order[::-1] if inverse else order
    m3 = _matmul(_matmul(per_axis[seq[0]], per_axis[seq[1]]), per_axis[seq[2]])
    m = np.zeros((len(degrees), 4, 4))
    m[:, :3, :3] = m3
    m[:, 3, 3] = 1.0
    return m


def _op_matrix(kind: str, inverse: bool, v: np.ndarray) -> np.ndarray:
    """``UsdGeomXformOp::GetOpTransform`` rows (n, 4, 4) of one op's values ``v`` (n, width)."""
    n = len(v)
    if kind == "transform":
        return v.reshape(n, 4, 4).copy()
    if kind == "orient":
        return _orient(v, inverse)
    if kind in ("rotateX", "rotateY", "rotateZ"):
        d = v[:, 0]
        return _axis_rotation(_AXIS[kind[-1]], -d if inverse else d, 4)
    if kind.startswith("rotate"):
        return _euler(kind[len("rotate"):], v, inverse)
    m = np.zeros((n, 4, 4))
    m[:, 3, 3] = 1.0
    if kind == "translate":
        m[:, 0, 0] = m[:, 1, 1] = m[:, 2, 2] = 1.0
        m[:, 3, :3] = -v if inverse else v
    else:  # scale
        s = 1 / v if inverse else v
        m[:, 0, 0], m[:, 1, 1], m[:, 2, 2] = s[:, 0], s[:, 1], s[:, 2]
    return m


def _split_pairs(ops, kinds) -> bool:
    """Whether an op and its ``!invert!`` partner, adjacent in ``ops``, have an op without attribute between
    them in ``xformOpOrder``: OpenUSD pairs them by their places in the order, gaps included, so there they
    do not cancel (a NaN in T stays NaN) while here they would (robust's fuzz find)."""
    if not ops:
        return False
    tokens = [str(t) for t in (ops[0].GetAttr().GetPrim().GetAttribute("xformOpOrder").Get() or [])]
    if "!resetXformStack!" in tokens:
        tokens = tokens[len(tokens) - tokens[::-1].index("!resetXformStack!"):]
    if len(tokens) == len(ops):
        return False
    places, j = [], 0
    for op in ops:  # ops are the order's tokens that have attributes, in order
        name = op.GetOpName()
        while j < len(tokens) and tokens[j] != name:
            j += 1
        places.append(j)
        j += 1
    return any(kinds[k - 1][3] == kinds[k][3] and kinds[k - 1][1] != kinds[k][1] and places[k] - places[k - 1] != 1
               for k in range(1, len(ops)))


def local_rows(ops, values: dict, n: int) -> np.ndarray | None:
    """Row-vector local matrices (n, 4, 4) of ``ops`` from ``values`` {op name: :class:`OpValues` at n times}, or None.

    None when the stack holds an op :func:`composable` refuses.
    """
    kinds = op_kinds(ops)
    if not _composable(kinds) or _split_pairs(ops, kinds):
        return None
    identity = np.eye(4)
    xform = np.broadcast_to(identity, (n, 4, 4)).copy()
    names = [op.GetOpName() for op in ops]
    k = len(ops) - 1
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        while k >= 0:
            kind, inverse, _, attr_name = kinds[k]
            if k > 0 and kinds[k - 1][3] == attr_name and kinds[k - 1][1] != inverse:
                k -= 2  # an adjacent op / !invert!op pair cancels
                continue
            vals = values[names[k]]
            m = _op_matrix(kind, inverse, vals.values if vals.present.all() else np.where(vals.present[:, None], vals.values, 0.0))
            skip = ~vals.present | np.all(m == identity, axis=(1, 2))
            if not skip.all():
                xform = np.where(skip[:, None, None], xform, _matmul(xform, m))
            k -= 1
    return xform
