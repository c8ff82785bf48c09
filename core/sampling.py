"""Sample times (SPEC §5) and extrapolation outside a track's keys."""
from __future__ import annotations

import math

import numpy as np

from .errors import KeybakeError

__all__ = ["sample_times", "extrapolate_times", "EXTRAPOLATIONS", "MAX_SAMPLES", "BYTES_PER_SAMPLE"]

EXTRAPOLATIONS = ("hold", "loop", "pingpong")
#: Default ceiling on samples × tracks (``--max-samples``).
MAX_SAMPLES = 50_000_000
#: Output bytes per sample of one track: translation, rotation, scale, time.
BYTES_PER_SAMPLE = 8 * (3 + 4 + 3 + 1)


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


def sample_times(*, start: float, end: float, step: float | None = None, times=None,
                 key_times=None, tracks: int = 1, max_samples: int = MAX_SAMPLES) -> np.ndarray:
    """The sample times of a resample, in time codes.

    Parameters
    ----------
    start, end : float
        Inclusive range; ``end >= start``.
    step : float, optional
        Δ between samples: ``t_k = start + k·Δ`` for
        ``k = 0 … floor((end − start)/Δ + 1e-9)``, by multiplication.
    times : array_like, shape (m,), optional
        Explicit strictly increasing times (instead of ``step``), kept if
        inside [start, end].
    key_times : array_like, optional
        Extra times (``--keep-keys``) merged in when inside the range.
    tracks : int
        Number of tracks, for the ``max_samples`` guard.
    max_samples : int
        Refuse (before allocating) when samples × tracks exceeds this.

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
        step = _positive("step", step)
        # decide on the count in floating point first: a huge range or a tiny
        # step must be refused here, before any array exists
        span = (end - start) / step + 1e-9
        count = math.floor(span) + 1 if math.isfinite(span) else math.inf  # an int, however large
        _guard(count, tracks, max_samples)
        out = start + np.arange(count, dtype=np.float64) * step
        # the 1e-9 slack may admit a last sample a hair past the end
        # (start 1e-15, end 1, step 1 -> 1.000000000000001): it is the end
        if out.size and out[-1] > end:
            out[-1] = end
    if key_times is not None:
        keys = np.asarray(key_times, dtype=np.float64)
        out = np.union1d(out, keys[(keys >= start) & (keys <= end)])
    _guard(out.size, tracks, max_samples)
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


def _guard(count, tracks: int, max_samples: int) -> None:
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
            f"exceeds the limit of {max_samples}; expected fewer samples (narrow --start/--end, "
            f"lower --fps, or raise the limit with --max-samples)",
            param="max_samples",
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
    if mode not in EXTRAPOLATIONS:
        raise KeybakeError(f"expected one of {', '.join(EXTRAPOLATIONS)}, got {mode!r}", param="extrapolate")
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
