"""``resample``: evaluate every track at new sample times (SPEC §5, §6)."""
from __future__ import annotations

import numpy as np

from .errors import KeybakeError
from .interpolate import NO_EULER_METHODS, build_keys, build_query, get_method
from .model import Animation
from .quaternion import quat_make_continuous
from .sampling import MAX_SAMPLES, extrapolate_times, sample_times

__all__ = ["resample", "evaluate", "RESAMPLE_DEFAULTS", "CHUNK_SAMPLES"]

RESAMPLE_DEFAULTS = dict(
    fps=None, step=None, times=None, start=None, end=None, method="slerp",
    keep_keys=False, extrapolate="hold", max_samples=MAX_SAMPLES,
)

#: Samples evaluated per block, bounding the temporaries of the maths.
CHUNK_SAMPLES = 1 << 16


#: Methods whose output is known to be unit quaternions (trusted fast path).
BUILTIN_METHODS = ("slerp", "nlerp", "screw", "dlb", "euler", "step")


def _all_finite(a) -> bool:
    """True if ``a`` (or None) is finite: a sum is finite iff no NaN/Inf, barring overflow (then the slow check runs)."""
    if a is None:
        return True
    with np.errstate(over="ignore", invalid="ignore"):
        return bool(np.isfinite(np.add.reduce(a.reshape(-1))))


def _step(animation: Animation, fps, step) -> float | None:
    if fps is not None and step is not None:
        raise KeybakeError("expected at most one of --fps and --step, got both", where="--fps/--step")
    if step is not None:
        return float(step)  # checked (positive, finite) by sample_times
    fps_given = fps is not None
    fps = animation.frames_per_second if fps is None else float(fps)
    if not (np.isfinite(fps) and fps > 0):
        raise KeybakeError(f"expected a positive number, got {fps:g}",
                           where="--fps" if fps_given else "framesPerSecond")
    step = animation.time_codes_per_second / fps
    if not (np.isfinite(step) and step > 0):  # e.g. --fps 1e-320: the step overflows
        raise KeybakeError(f"expected a frame rate giving a finite step (timeCodesPerSecond / fps), "
                           f"got {fps:g}, a step of {step:g}", where="--fps" if fps_given else "framesPerSecond")
    return step


def _range(animation: Animation, start, end) -> tuple[float, float]:
    first, last = animation.key_time_range()
    if start is None:
        start = animation.start_time_code if animation.start_time_code is not None else first
    if end is None:
        end = animation.end_time_code if animation.end_time_code is not None else last
    return float(start), float(end)


def evaluate(tracks, times, *, method: str = "slerp", extrapolate: str = "hold"):
    """Evaluate ``tracks`` at ``times``.

    Parameters
    ----------
    tracks : sequence of Track
    times : ndarray, shape (m,)
    method : str
        A key of :data:`keybake.interpolate.METHODS`.
    extrapolate : {"hold", "loop", "pingpong"}

    Returns
    -------
    translation : ndarray, shape (tracks, m, 3)
    rotation : ndarray, shape (tracks, m, 4)
        Sign-continuous along the samples of each track.
    scale : ndarray, shape (tracks, m, 3)
    euler : ndarray, shape (tracks, m, 3) or None
        Degrees, for the methods that produce Euler angles.
    """
    fn = get_method(method)
    times = np.asarray(times, dtype=np.float64)
    n, m = len(tracks), times.size
    if n == 0:  # nothing to evaluate (an animation without tracks)
        return np.zeros((0, m, 3)), np.zeros((0, m, 4)), np.zeros((0, m, 3)), None
    keys = build_keys(tracks, euler=method not in NO_EULER_METHODS)
    out_t, out_r, out_s = np.empty((n * m, 3)), np.empty((n * m, 4)), np.empty((n * m, 3))
    out_e = None
    into = getattr(fn, "into", None)
    # overflow to Inf/NaN is refused by _check_finite below, naming the track
    with np.errstate(over="ignore", invalid="ignore"):
        for j0, j1, s0, s1 in _blocks(n, m):
            sub = times[s0:s1]
            local = [extrapolate_times(sub, t.times[0], t.times[-1], extrapolate) for t in tracks[j0:j1]]
            query = build_query(keys, local, range(j0, j1))
            sl = slice(j0 * m + s0, (j1 - 1) * m + s1)
            if into is not None:
                into(keys, query, out_t[sl], out_r[sl], out_s[sl])
                continue
            t, r, s, e = fn(keys, query)
            out_t[sl], out_r[sl], out_s[sl] = t, r, s
            if e is not None:
                if out_e is None:
                    out_e = np.empty((n * m, 3))
                out_e[sl] = e
    _check_finite(tracks, times, method, out_t, out_r, out_s, out_e)
    quat_make_continuous(out_r.reshape(n, m, 4), axis=1, inplace=True)
    for a in (out_t, out_r, out_s, out_e):
        if a is not None:
            a.setflags(write=False)  # tracks will share these buffers, read-only
    shape = lambda a: None if a is None else a.reshape(n, m, -1)  # noqa: E731
    return shape(out_t), shape(out_r), shape(out_s), shape(out_e)


def _blocks(n: int, m: int):
    """(first track, end track, first sample, end sample) of blocks of about CHUNK_SAMPLES.

    Whole tracks are grouped, and one long track is sliced, so the query and
    the maths' temporaries never exceed one block.
    """
    per_block = max(1, CHUNK_SAMPLES // max(m, 1))
    for j0 in range(0, n, per_block):
        j1 = min(n, j0 + per_block)
        if j1 - j0 > 1:
            yield j0, j1, 0, m
        else:
            for s0 in range(0, m, CHUNK_SAMPLES):
                yield j0, j1, s0, min(m, s0 + CHUNK_SAMPLES)


def _check_finite(tracks, times, method, *arrays) -> None:
    """No NaN or Inf leaves keybake: refuse (naming track and time) instead."""
    m = times.size
    for a in arrays:
        if _all_finite(a):
            continue
        ok = np.isfinite(a).all(axis=1)
        if not ok.all():
            k = int(np.flatnonzero(~ok)[0])
            track, t = tracks[k // m], times[k % m]
            raise KeybakeError(
                f"--method {method}: the interpolated transform overflows at t={t:g} (keys too large for "
                f"this method); expected keys whose values stay well inside the range of doubles",
                file=None, where=track.label)


def resample(animation: Animation, fps=None, step=None, times=None, start=None, end=None,
             method: str = "slerp", keep_keys: bool = False, extrapolate: str = "hold",
             max_samples: int = MAX_SAMPLES) -> Animation:
    """Bake ``animation`` at new sample times.

    Parameters
    ----------
    animation : Animation
    fps : float, optional
        Samples per second; Δ = timeCodesPerSecond / fps time codes.
        Default: the animation's framesPerSecond.
    step : float, optional
        Δ in time codes (exclusive with ``fps`` and ``times``).
    times : array_like, optional
        Explicit sample times.
    start, end : float, optional
        Range; default the source's start/end time codes, else its key range.
    method : {"slerp", "nlerp", "screw", "dlb", "euler", "step"}
    keep_keys : bool
        Also sample at every original key time inside the range.
    extrapolate : {"hold", "loop", "pingpong"}
    max_samples : int
        Refuse when samples × tracks exceeds this, before allocating.

    Returns
    -------
    Animation
        Every track sampled at the same times; start/end = the sample range;
        timing and metadata of the source kept.
    """
    if times is not None and (fps is not None or step is not None):
        raise KeybakeError("expected only one of --times, --fps and --step, got more", where="--times")
    get_method(method)
    start, end = _range(animation, start, end)
    delta = None if times is not None else _step(animation, fps, step)
    key_times = np.concatenate([t.times for t in animation.tracks]) if keep_keys and animation.tracks else None
    samples = sample_times(start=start, end=end, step=delta, times=times, key_times=key_times,
                           tracks=len(animation.tracks), max_samples=max_samples)
    if samples.size == 0:
        raise KeybakeError(f"expected at least one sample time inside [{start:g}, {end:g}], got none", where="--times")
    tracks = animation.tracks
    t, r, s, e = evaluate(tracks, samples, method=method, extrapolate=extrapolate)
    samples = np.array(samples, dtype=np.float64)
    samples.setflags(write=False)
    # evaluate() refused NaN/Inf already; a scale through zero or a method of
    # unknown provenance goes through the validating constructor.
    trusted = method in BUILTIN_METHODS and not np.any(s == 0)
    make = (lambda tr: tr._with_checked_keys) if trusted else (lambda tr: tr.with_keys)  # noqa: E731
    baked = tuple(
        make(track)(samples, t[j], r[j], s[j], euler=None if e is None or track.euler_order is None else e[j])
        for j, track in enumerate(tracks)
    )
    return animation.replace(tracks=baked, start_time_code=float(samples[0]), end_time_code=float(samples[-1]))
