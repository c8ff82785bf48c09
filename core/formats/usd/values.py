"""Values checked against the type they are written in, before anything is written.

A value that a ``float`` or ``half`` cannot hold would be written as ``inf``
(the file then reopens with infinities keybake refuses), and a tiny non-zero
scale would be rounded to 0 (a singular transform keybake cannot read back) or to a
subnormal that has lost most of its digits.
:func:`first_unwritable` finds the first such value, vectorised;
:func:`refusal` turns it into a KeybakeError naming the track, channel, time
and value.  Non-finite values (NaN, Inf) are refused in every precision with
the same message.
"""
from __future__ import annotations

import numpy as np

from ...errors import KeybakeError

__all__ = ["LIMITS", "first_unwritable", "refusal", "is_constant"]

#: Largest finite value of each scalar type.
LIMITS = {"double": float(np.finfo(np.float64).max), "float": float(np.finfo(np.float32).max),
          "half": float(np.finfo(np.float16).max)}
_DTYPES = {"double": np.float64, "float": np.float32, "half": np.float16}
#: Smallest normal number of each type: below it a value keeps fewer digits (subnormal) or becomes 0.
_NORMAL = {p: float(np.finfo(d).smallest_normal) for p, d in _DTYPES.items()}


def first_unwritable(values, precision: str, *, nonzero: bool = False):
    """The first value ``precision`` cannot carry, as ``(sample index, value, why)``, or None.

    Parameters
    ----------
    values : array_like, shape (n, ...)
        Sample rows (the first axis is the sample).
    precision : {"double", "float", "half"}
    nonzero : bool
        The values are scales: a non-zero value below the type's smallest
        normal number cannot be written either (it would round to 0, which
        keybake cannot read back, or to a subnormal that has lost digits:
        3e-8 as a half is 6e-8).
    """
    a = np.asarray(values, dtype=np.float64)
    rows = a.reshape(a.shape[0], -1) if a.ndim else a.reshape(1, 1)
    if rows.size == 0:
        return None
    mags = np.abs(rows)
    top = mags.max()  # NaN propagates
    if top <= LIMITS[precision] and (not nonzero or precision == "double" or _no_tiny(mags, precision)):
        return None  # the common case, one pass; the rest only locates what is wrong
    bad = ~np.isfinite(rows)
    if bad.any():
        i, k = np.argwhere(bad)[0]
        return int(i), float(rows[i, k]), "finite numbers"
    limit = LIMITS[precision]
    over = np.abs(rows) > limit
    if over.any():
        i, k = np.argwhere(over)[0]
        return int(i), float(rows[i, k]), f"values a {precision} holds (|x| <= {limit:.6g})"
    if nonzero and precision != "double":
        lost = (np.abs(rows) < _NORMAL[precision]) & (rows != 0)
        if lost.any():
            i, k = np.argwhere(lost)[0]
            return int(i), float(rows[i, k]), (f"scales a {precision} holds to its precision, |x| >= "
                                               f"{_NORMAL[precision]:.3g} or 0 (smaller ones round to 0 or lose "
                                               "digits)")
    return None


def _no_tiny(mags, precision: str) -> bool:
    """No non-zero magnitude below ``precision``'s smallest normal number."""
    return not np.any((mags < _NORMAL[precision]) & (mags > 0))


def refusal(found, *, track: str, channel: str, times, widen: str | None = None) -> KeybakeError:
    """The KeybakeError for :func:`first_unwritable`'s ``found`` at ``times[found[0]]``."""
    i, value, why = found
    hint = f"; {widen}" if widen and why != "finite numbers" else ""
    return KeybakeError(f"expected {why}, got {value!r}{hint}", track=track, channel=channel,
                        time=float(times[i]))


def is_constant(values, tol: float) -> bool:
    """Whether every sample equals the first within ``tol`` (relative, absolute below magnitude 1).

    ``|v_i - v_0| <= tol * max(|v_0|, 1)`` componentwise.
    """
    a = np.asarray(values, dtype=np.float64)
    rows = a.reshape(a.shape[0], -1)
    return bool(np.all(np.abs(rows - rows[0]) <= tol * np.maximum(np.abs(rows[0]), 1.0)))
