"""Fast ``.usda`` text for time-sampled values, straight from numpy.

Python's ``repr`` of a float costs ~0.3 µs; a bake writes millions of them.
orjson formats a whole float64 array with the shortest round-trip decimal of
each value (the same digits ``repr`` chooses, spelled ``1e-7`` instead of
``1e-07``, both valid ``.usda``) at a small fraction of that cost.  This
module turns that output into ``timeSamples`` blocks with a handful of
C-level ``split`` / ``join`` calls and no per-sample Python work:

    double3 xformOp:translate.timeSamples = {
        0.0: (1.5,-2.0,0.25),
        1.0: (1.5,-2.0,0.3),
    }

Only finite values may be formatted (orjson writes NaN as ``null``); keybake
never produces others, and :func:`format_doubles` refuses them.
"""
from __future__ import annotations

import numpy as np
import orjson

from ..errors import KeybakeError

__all__ = ["format_doubles", "time_samples"]

_OPT = orjson.OPT_SERIALIZE_NUMPY
_PREFIX_CACHE: dict = {}


def format_doubles(values) -> list:
    """Shortest round-trip text (bytes) of each float64 in ``values`` (any shape), flattened."""
    a = np.ascontiguousarray(values, dtype=np.float64).reshape(-1)
    if a.size == 0:
        return []
    if not np.isfinite(a).all():
        raise KeybakeError("internal error: non-finite value in USD output")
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


def time_samples(type_name: str, name: str, times, values, indent: str = "") -> str:
    """``type name.timeSamples = { t: value, … }`` text for float64 samples.

    Parameters
    ----------
    type_name, name : str
        e.g. ``"double3"``, ``"xformOp:translate"``.
    times : array_like, shape (n,)
    values : array_like, shape (n,) for a scalar or (n, k) for a k-tuple
        (``double3``, ``quatd`` w first, as ``.usda`` writes it).
    indent : str
        Indentation of the attribute line; samples get four more spaces.

    Returns
    -------
    str
        The block, ending with a newline; values round-trip exactly.
    """
    times = np.ascontiguousarray(times, dtype=np.float64).reshape(-1)
    values = np.ascontiguousarray(values, dtype=np.float64)
    n = times.size
    if values.shape[:1] != (n,) or values.ndim not in (1, 2):
        raise KeybakeError(f"internal error: expected {n} sample rows, got shape {values.shape}")
    head = f"{indent}{type_name} {name}.timeSamples = {{\n".encode()
    tail = f"{indent}}}\n".encode()
    if n == 0:
        return (head + tail).decode()
    inner = (indent + "    ").encode()
    if values.ndim == 1:
        cells = format_doubles(values)
        seps = _separators(times, inner, b"", b"")
    else:
        if not np.isfinite(values).all():
            raise KeybakeError("internal error: non-finite value in USD output")
        body = orjson.dumps(values, option=_OPT)  # b"[[a,b,c],[d,e,f]]"
        cells = body[2:-2].split(b"],[") if values.shape[1] else [b""] * n
        seps = _separators(times, inner, b"(", b")")
    parts = [None] * (2 * n + 1)
    parts[0::2] = seps
    parts[1::2] = cells
    return (head + b"".join(parts) + tail).decode()
