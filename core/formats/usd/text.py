"""Fast ``.usda`` text for time-sampled values, straight from numpy.

Python's ``repr`` of a float costs ~0.3 µs; a bake writes millions of them.
orjson formats a whole array with the shortest round-trip decimal of each
value (the same digits ``repr`` chooses, spelled ``1e-7`` instead of
``1e-07``, both valid ``.usda``; float32 values get the shortest text that
round-trips as float32) at a small fraction of that cost.  This module turns
that output into ``timeSamples`` blocks with a handful of C-level ``split`` /
``replace`` / ``join`` calls and no per-sample Python work:

    double3 xformOp:translate.timeSamples = {
        0.0: (1.5,-2.0,0.25),
        1.0: (1.5,-2.0,0.3),
    }

:func:`default_value` writes one value as the attribute's default
(``double3 xformOp:scale = (1,1,1)``) from the same cells.

One emitter serves every value this package writes: scalars (``double``),
tuples (``double3``, ``quatd`` w first, as ``.usda`` writes it), matrices
(``matrix4d``, rows as written) and arrays of tuples (``float3[]``,
``quatf[]``, ``half3[]`` of a SkelAnimation), in double, float or half
precision.

Only finite values may be formatted (orjson writes NaN as ``null``); keybake
never produces others, and :func:`format_doubles` refuses them.
"""
from __future__ import annotations

import numpy as np
import orjson

from ...errors import KeybakeError

__all__ = ["format_doubles", "time_samples", "time_samples_bytes", "default_value", "default_value_bytes",
           "declaration", "rounded", "PRECISION_DTYPES"]

_OPT = orjson.OPT_SERIALIZE_NUMPY
_PREFIX_CACHE: dict = {}
#: Precision name -> the dtype its values are rounded to before formatting.
#: Half values are formatted as the float64 of the rounded half (orjson has
#: no float16), which is the half's exact shortest text.
PRECISION_DTYPES = {"double": np.float64, "float": np.float32, "half": np.float16}
_HALF_MAX = float(np.finfo(np.float16).max)


def rounded(values, precision: str, *, native: bool = False) -> np.ndarray:
    """``values`` rounded to ``precision``; refuses non-finite values.

    The array is float64 for ``half`` (what orjson can format) unless
    ``native``, which keeps the float16 (what ``Vt.HalfArray`` takes).
    """
    if precision == "half":
        a = np.ascontiguousarray(values, dtype=np.float64)
        if a.size and np.max(np.abs(a), initial=0.0) > _HALF_MAX:  # NaN passes here, refused below
            raise KeybakeError(f"expected values a half can hold (|x| <= {_HALF_MAX:g}), "
                               f"got {np.max(np.abs(a)):g}")
        a = a.astype(np.float16)
        if not native:
            a = a.astype(np.float64)
    else:
        a = np.ascontiguousarray(values, dtype=PRECISION_DTYPES[precision])
    if a.size and not np.isfinite(a).all():
        raise KeybakeError("internal error: non-finite value in USD output")
    return a


def format_doubles(values) -> list:
    """Shortest round-trip text (bytes) of each float64 in ``values`` (any shape), flattened."""
    a = rounded(values, "double").reshape(-1)
    if a.size == 0:
        return []
    return orjson.dumps(a, option=_OPT)[1:-1].split(b",")


def _separators(times, indent: bytes, open_: bytes, close: bytes) -> list:
    """The n + 1 constant pieces between the n values: ``indent t0: (``, ``),\n indent t1: (``, …, ``),\n``.

    Cached per (times, indent, brackets): every track of a bake shares its sample times.
    """
    key = (times.tobytes(), indent, open_, close)
    hit = _PREFIX_CACHE.get(key)
    if hit is None:
        texts = format_doubles(times)
        end = close + b",\n"
        hit = [indent + texts[0] + b": " + open_] + [end + indent + t + b": " + open_ for t in texts[1:]] + [end]
        if len(_PREFIX_CACHE) > 16:
            _PREFIX_CACHE.clear()
        _PREFIX_CACHE[key] = hit
    return hit


def _cells(values: np.ndarray, array: bool) -> tuple:
    """(text of each sample without its outer brackets, opening bracket, closing bracket).

    ``values`` is (n,) scalars, (n, k) tuples, or (n, r, c): a matrix (rows are
    tuples) or, when ``array``, an array of r tuples.
    """
    n = values.shape[0]
    if values.ndim == 1:
        return orjson.dumps(values, option=_OPT)[1:-1].split(b","), b"", b""
    if values.ndim == 2:
        if not values.shape[1]:
            return [b""] * n, b"(", b")"
        return orjson.dumps(values, option=_OPT)[2:-2].split(b"],["), b"(", b")"
    if not values.shape[1] or not values.shape[2]:
        raise KeybakeError(f"internal error: expected non-empty rows per sample, got shape {values.shape}")
    body = orjson.dumps(values, option=_OPT)[3:-3]  # b"a,b],[c,d]],[[e,f],[g,h"
    cells = body.replace(b"]],[[", b"\0").replace(b"],[", b"),(").split(b"\0")
    return cells, (b"[(" if array else b"(("), (b")]" if array else b"))")


def time_samples_bytes(type_name: str, name: str, times, values, indent: str = "", precision: str = "double") -> bytes:
    """``type name.timeSamples = { t: value, … }`` text.

    Parameters
    ----------
    type_name, name : str
        e.g. ``"double3"``, ``"xformOp:translate"``; a type ending in ``[]``
        (``"quatf[]"``) writes each sample as an array of tuples.
    times : array_like, shape (n,)
        Time codes, always written as doubles.
    values : array_like, shape (n,), (n, k), (n, r, c) or (n, J, k)
        A scalar, a k-tuple, an r x c matrix (rows as written: row-vector
        for ``matrix4d``) or, for an array type, J k-tuples per sample.
    indent : str
        Indentation of the attribute line; samples get four more spaces.
    precision : {"double", "float", "half"}
        The scalar type of the attribute: values are rounded to it and
        written with the shortest text that round-trips in it.

    Returns
    -------
    bytes
        The block (UTF-8), ending with a newline; values round-trip exactly.
    """
    times = np.ascontiguousarray(times, dtype=np.float64).reshape(-1)
    values = rounded(values, precision)
    n = times.size
    array = type_name.endswith("[]")
    if values.shape[:1] != (n,) or values.ndim not in ((3,) if array else (1, 2, 3)):
        raise KeybakeError(f"internal error: expected {n} sample rows for {type_name}, got shape {values.shape}")
    head = f"{indent}{type_name} {name}.timeSamples = {{\n".encode()
    tail = f"{indent}}}\n".encode()
    if n == 0:
        return head + tail
    cells, open_, close = _cells(values, array)
    seps = _separators(times, (indent + "    ").encode(), open_, close)
    parts = [None] * (2 * n + 1)
    parts[0::2] = seps
    parts[1::2] = cells
    parts[0] = head + parts[0]  # one join, no copy of the block to add its first and last lines
    parts[-1] = parts[-1] + tail
    return b"".join(parts)


def time_samples(type_name: str, name: str, times, values, indent: str = "", precision: str = "double") -> str:
    """:func:`time_samples_bytes` as a ``str``."""
    return time_samples_bytes(type_name, name, times, values, indent, precision).decode()


def default_value_bytes(type_name: str, name: str, value, indent: str = "", precision: str = "double") -> bytes:
    """``type name = value`` text: one value (a sample row of :func:`time_samples`) as the default."""
    values = rounded(np.asarray(value)[None], precision)
    array = type_name.endswith("[]")
    cells, open_, close = _cells(values, array)
    return f"{indent}{type_name} {name} = ".encode() + open_ + cells[0] + close + b"\n"


def default_value(type_name: str, name: str, value, indent: str = "", precision: str = "double") -> str:
    """:func:`default_value_bytes` as a ``str``."""
    return default_value_bytes(type_name, name, value, indent, precision).decode()


def declaration(type_name: str, name: str, indent: str = "") -> bytes:
    """``type name``: an attribute with neither default nor samples (they are authored through the Sdf API)."""
    return f"{indent}{type_name} {name}\n".encode()
