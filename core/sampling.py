"""Sample times (SPEC §5) and extrapolation outside a track's keys."""
from __future__ import annotations

import math
from fractions import Fraction

import numpy as np

from .errors import KeybakeError, expect_choice

__all__ = ["sample_times", "grid_times", "extrapolate_times", "EXTRAPOLATIONS", "MAX_SAMPLES", "MAX_MEMORY",
           "BYTES_PER_SAMPLE"]

EXTRAPOLATIONS = ("hold", "loop", "pingpong")
#: Default ceiling on samples × tracks (``--max-samples``).
MAX_SAMPLES = 50_000_000
#: Output bytes per sample of one track: translation, rotation, scale, time
#: (measured: 87 B peak per sample for resample alone, bench/memory_per_sample.py).
#: Writing a format costs more: see ``keybake.formats.BYTES_PER_SAMPLE``.
BYTES_PER_SAMPLE = 8 * (3 + 4 + 3 + 1)
#: Default ceiling on the estimated peak memory of a bake (``--max-memory``): 8 GiB.
MAX_MEMORY = 8 * 1024 ** 3


def _positive(name: str, value) -> float:
    value = float(value)
    if not (math.isfinite(value) and value > 0):
        raise KeybakeError(f"expected a positive number, got {value:g}", param=name)
    return value


def _finite(name: str, value) -> float:
    value = float(value)
    if not math.isfinite(value):
        raise KeybakeError(f"expected a finite number, got {value:g}", param=name)
    return value


#: Largest integer below which float64 integers are exact.
_EXACT = 2.0 ** 53


def _decimal(x: float) -> Fraction:
    """The number as its shortest decimal text says (0.1 is 1/10): what the user typed or the file holds."""
    return Fraction(repr(float(x)))


def _rational_grid(start: float, step: Fraction, count: int):
    """``start + k·step`` (k < count) correctly rounded, or None when the exact route does not apply.

    Numbers are taken as their shortest decimals (:func:`_decimal`).  With
    ``start = a/d``, ``step = b/c`` reduced, ``t_k = (a·c + k·b·d) / (c·d)``:
    when the numerators and the denominator are integers below 2**53 they are
    exact in float64, and one division rounds the exact quotient once
    (3·24/60 gives 1.2, not 1.2000000000000002).
    """
    s = _decimal(start)
    num0, num_step, den = s.numerator * step.denominator, step.numerator * s.denominator, s.denominator * step.denominator
    if count <= 1:
        num_step = 0
    last = abs(num0) + abs(num_step) * max(count - 1, 0)
    if den >= _EXACT or last >= _EXACT:
        return None
    return (float(num0) + np.arange(count, dtype=np.float64) * float(num_step)) / float(den)


def grid_times(start: float, end: float, step: float | None = None, *, rate=None, tracks: int = 1,
               max_samples: int = MAX_SAMPLES, max_memory: float | None = None,
               bytes_per_sample: float = BYTES_PER_SAMPLE) -> np.ndarray:
    """``start, start + Δ, …`` up to ``end``, and ``end`` itself when the grid misses it.

    Parameters
    ----------
    start, end : float
    step : float, optional
        Δ in time codes.
    rate : (float, float), optional
        ``(timeCodesPerSecond, fps)``: Δ = timeCodesPerSecond / fps as an
        exact ratio (instead of ``step``).
    """
    if rate is not None:
        tcps, fps = (_positive(n, v) for n, v in (("time_codes_per_second", rate[0]), ("fps", rate[1])))
        exact = _decimal(tcps) / _decimal(fps)
        step = tcps / fps
    else:
        step = _positive("step", step)
        exact = _decimal(step)
    # decide on the count first: a huge range or a tiny step must be refused
    # here, before any array exists
    span = _decimal(end) - _decimal(start)
    with np.errstate(over="ignore"):
        approx = (end - start) / step
    count = (span // exact) + 1 if math.isfinite(approx) else math.inf  # an int, however large
    _guard(count, tracks, max_samples, max_memory, bytes_per_sample)
    count = int(count)
    out = _rational_grid(start, exact, count)
    if out is None:  # a start with many digits: exact offsets, one more rounding adding the start
        offsets = _rational_grid(0.0, exact, count)
        out = start + (offsets if offsets is not None else np.arange(count, dtype=np.float64) * step)
    out = np.minimum(out, end)
    if out[-1] < end:  # the range's end pose is always baked (as Maya's bakeResults does)
        _guard(count + 1, tracks, max_samples, max_memory, bytes_per_sample)
        out = np.append(out, end)
    if out.size > 1 and not np.all(np.diff(out) > 0):
        i = int(np.flatnonzero(np.diff(out) <= 0)[0])
        raise KeybakeError(f"expected a step the time codes near {out[i]:g} can resolve, got {step:g} "
                           f"(consecutive samples round to the same time)", param="fps" if rate else "step")
    return out


def sample_times(*, start: float, end: float, step: float | None = None, times=None,
                 key_times=None, tracks: int = 1, max_samples: int = MAX_SAMPLES, rate=None,
                 max_memory: float | None = None, bytes_per_sample: float = BYTES_PER_SAMPLE) -> np.ndarray:
    """The sample times of a resample, in time codes.

    Parameters
    ----------
    start, end : float
        Inclusive range; ``end >= start``.
    step : float, optional
        Δ between samples: ``t_k = start + k·Δ`` for
        ``k = 0 … floor((end − start)/Δ)`` (exactly), plus ``end`` itself
        when the grid misses it.  Each time is the exact ``start + k·Δ``
        correctly rounded when start and Δ are ratios of integers below
        2**53 (the usual case: numbers are read as their shortest
        decimals); with a start of many digits ``start + (k·Δ rounded)``
        (within one ulp).
    rate : (float, float), optional
        ``(timeCodesPerSecond, fps)`` instead of ``step``: Δ is their exact
        ratio (24/60 is 0.4 exactly, so 3 steps give 1.2).
    times : array_like, shape (m,), optional
        Explicit strictly increasing times (instead of ``step``), kept if
        inside [start, end].
    key_times : array_like, optional
        Extra times (``--keep-keys``) merged in when inside the range.
    tracks : int
        Number of tracks, for the ``max_samples`` guard.
    max_samples : int
        Refuse (before allocating) when samples × tracks exceeds this.
    max_memory : float, optional
        Refuse (before allocating) when samples × tracks × ``bytes_per_sample``
        exceeds this many bytes.

    Returns
    -------
    ndarray, shape (m,)
        Strictly increasing.
    """
    start = _finite("start", start)
    end = _finite("end", end)
    if end < start:
        raise KeybakeError(f"expected an end >= the start ({start:g}), got {end:g}", param="end")
    if times is not None:
        out = np.asarray(times, dtype=np.float64).reshape(-1)
        if out.size == 0 or not np.all(np.isfinite(out)):
            raise KeybakeError("expected a non-empty list of finite numbers", param="times")
        bad = np.flatnonzero(out[1:] <= out[:-1])
        if bad.size:
            i = int(bad[0])
            raise KeybakeError(f"expected strictly increasing times, got {out[i + 1]:g} after {out[i]:g} "
                               f"(item {i + 1})", param="times")
        out = out[(out >= start) & (out <= end)]
    else:
        out = grid_times(start, end, step, rate=rate, tracks=tracks, max_samples=max_samples,
                         max_memory=max_memory, bytes_per_sample=bytes_per_sample)
    if key_times is not None:
        keys = np.asarray(key_times, dtype=np.float64)
        out = np.union1d(out, keys[(keys >= start) & (keys <= end)])
    _guard(out.size, tracks, max_samples, max_memory, bytes_per_sample)
    return out


def _size(nbytes: float) -> str:
    for unit in ("B", "KiB", "MiB", "GiB", "TiB", "PiB"):
        if nbytes < 1024 or unit == "PiB":
            break
        nbytes /= 1024
    return f"{nbytes:.3g} {unit}"


def _as_float(n) -> float:
    try:
        return float(n)
    except OverflowError:  # an int beyond the doubles
        return math.inf


def _count(n) -> str:
    n = _as_float(n)
    if not math.isfinite(n):
        return "more than 1e308"
    return f"{int(n)}" if n < 1e18 else f"{n:.3g}"


def _guard(count, tracks: int, max_samples: int, max_memory=None, bytes_per_sample: float = BYTES_PER_SAMPLE) -> None:
    """Refuse when ``count`` samples x ``tracks`` exceeds ``max_samples``.

    ``count`` may be a float (even inf): it is checked before it is used to
    size any array.
    """
    if isinstance(max_samples, bool) or not isinstance(max_samples, (int, float, np.integer)) or not max_samples >= 1:
        raise KeybakeError(f"expected a positive whole number, got {max_samples!r}", param="max_samples")
    tracks = max(int(tracks), 1)
    total = _as_float(count) * tracks
    if not total <= max_samples:  # also catches inf / nan
        raise KeybakeError(
            f"{_count(count)} samples x {tracks} tracks = {_count(total)} samples "
            f"{f'(~{_size(total * BYTES_PER_SAMPLE)} of output arrays) ' if math.isfinite(total) else ''}"
            f"exceeds the limit of {max_samples}; expected fewer samples (narrow {{start}}/{{end}}, "
            f"lower {{fps}}, or raise the limit with {{max_samples}})",
            param="max_samples", mentions=("start", "end", "fps", "max_samples"),
        )
    if max_memory is None:
        return
    if isinstance(max_memory, bool) or not isinstance(max_memory, (int, float, np.integer)) or not max_memory > 0:
        raise KeybakeError(f"expected a positive number of bytes, got {max_memory!r}", param="max_memory")
    need = total * float(bytes_per_sample)
    if not need <= max_memory:
        raise KeybakeError(
            f"{_count(count)} samples x {tracks} tracks = {_count(total)} samples need ~{_size(need)} "
            f"({bytes_per_sample:g} B per sample for this output, measured) and exceed the limit of "
            f"{_size(max_memory)}; expected fewer samples (narrow {{start}}/{{end}}, lower {{fps}}, "
            f"or raise the limit with {{max_memory}})",
            param="max_memory", mentions=("start", "end", "fps", "max_memory"),
        )


def extrapolate_times(t, first: float, last: float, mode: str = "hold") -> np.ndarray:
    """Map times outside ``[first, last]`` back inside, as the mode says.

    Parameters
    ----------
    t : ndarray, shape (m,)
    first, last : float
        The track's first and last key times.
    mode : {"hold", "loop", "pingpong"}
        hold clamps; loop repeats the key range; pingpong plays it forwards
        then backwards.  Times inside the range are never changed.
    """
    expect_choice(mode, EXTRAPOLATIONS, "extrapolate")
    t = np.asarray(t, dtype=np.float64)
    period = last - first
    if mode == "hold" or period <= 0:
        return np.clip(t, first, last)
    outside = (t < first) | (t > last)
    if mode == "loop":
        mapped = first + np.mod(t - first, period)
    else:
        phase = np.mod(t - first, 2.0 * period)
        mapped = first + np.where(phase > period, 2.0 * period - phase, phase)
    return np.where(outside, mapped, t)
