"""``resample``: evaluate every track at new sample times (SPEC §5, §6)."""
from __future__ import annotations

import numpy as np

from .errors import KeybakeError, warn
from .fidelity import FIDELITY_KEY, FIDELITY_TOL, check_fidelity, parse_fidelity_tol
from .methods import Method, build_keys, build_query, get_method
from .methods.base import Scratch, build_sorted_query, key_crossings, output_buffers
from .model import Animation, Track
from .quaternion import quat_make_continuous
from .sampling import BYTES_PER_SAMPLE, MAX_MEMORY, MAX_SAMPLES, extrapolate_times, sample_times

__all__ = ["resample", "evaluate", "evaluate_derivative", "RESAMPLE_DEFAULTS", "CHUNK_SAMPLES"]

RESAMPLE_DEFAULTS = dict(
    fps=None, step=None, times=None, start=None, end=None, method="slerp",
    keep_keys=False, extrapolate="hold", max_samples=MAX_SAMPLES, max_memory=MAX_MEMORY,
    fidelity_tol=FIDELITY_TOL, allow_empty=False,
)

#: Samples evaluated per block, bounding the temporaries of the maths.
CHUNK_SAMPLES = 1 << 16


def _all_finite(a) -> bool:
    """True if ``a`` (or None) is finite: a sum is finite iff no NaN/Inf, barring overflow (then the slow check runs)."""
    if a is None:
        return True
    with np.errstate(over="ignore", invalid="ignore"):
        return bool(np.isfinite(np.add.reduce(a.reshape(-1))))


def _step(animation: Animation, fps, step):
    """``(step, rate)``: the caller's step, or ``rate = (timeCodesPerSecond, fps)`` whose exact ratio is the step."""
    if fps is not None and step is not None:
        raise KeybakeError("expected at most one of {fps} and {step}, got both", param="step", mentions=("fps", "step"))
    if step is not None:
        return float(step), None  # checked (positive, finite) by sample_times
    fps_given = fps is not None
    fps = animation.frames_per_second if fps is None else float(fps)
    if not (np.isfinite(fps) and fps > 0):
        raise KeybakeError(f"expected a positive number, got {fps:g}", **_source(animation, "framesPerSecond", fps_given and "fps"))
    step = animation.time_codes_per_second / fps
    if not (np.isfinite(step) and step > 0):  # e.g. --fps 1e-320: the step overflows
        raise KeybakeError(f"expected a frame rate giving a finite step (timeCodesPerSecond / fps), "
                           f"got {fps:g}, a step of {step:g}", **_source(animation, "framesPerSecond", fps_given and "fps"))
    return None, (animation.time_codes_per_second, fps)


def _source(animation: Animation, field: str, param) -> dict:
    """Location of a value: the parameter the caller gave, else the source's metadata ``field`` in its file."""
    return dict(param=param) if param else dict(file=animation.source_path, where=field)


def _range(animation: Animation, start, end) -> tuple[float, float]:
    """The sample range: the caller's start/end, else the source's start/end time codes, else its key range.

    A range the caller did not ask for that runs backwards is refused here,
    naming where it came from (``endTimeCode`` of the file, not ``end``);
    the caller's own values are checked by :func:`sample_times`.
    """
    first, last = animation.key_time_range()
    start_given, end_given = start is not None, end is not None
    start_from = "startTimeCode" if animation.start_time_code is not None else "the first key"
    end_from = "endTimeCode" if animation.end_time_code is not None else "the last key"
    if start is None:
        start = animation.start_time_code if animation.start_time_code is not None else first
    if end is None:
        end = animation.end_time_code if animation.end_time_code is not None else last
    start, end = float(start), float(end)
    if not end_given and np.isfinite(start) and np.isfinite(end) and end < start:
        if start_given or end_from != "endTimeCode":
            raise KeybakeError(f"expected a start <= the end ({end_from}, {end:g}), got {start:g}",
                               **_source(animation, start_from, start_given and "start"))
        raise KeybakeError(f"expected an end >= the start ({start_from}, {start:g}), got {end:g}",
                           **_source(animation, "endTimeCode", None))
    return start, end


def evaluate(tracks, times, *, method="slerp", extrapolate: str = "hold", derivative: int = 0):
    """Evaluate ``tracks`` at ``times``.

    Parameters
    ----------
    tracks : sequence of Track
    times : ndarray, shape (m,)
    method : str or Method
        A key of :data:`keybake.methods.METHODS` (or a Method object).
    extrapolate : {"hold", "loop", "pingpong"}
    derivative : {0, 1, 2}
        1 or 2: return the first or second time derivatives instead (see
        :func:`evaluate_derivative`).

    Returns
    -------
    translation : ndarray, shape (tracks, m, 3)
    rotation : ndarray, shape (tracks, m, 4)
        Sign-continuous along the samples of each track.
    scale : ndarray, shape (tracks, m, 3)
    euler : ndarray, shape (tracks, m, 3) or None
        Degrees, for the methods that produce Euler angles.
    """
    if derivative:
        return evaluate_derivative(tracks, times, method=method, extrapolate=extrapolate, order=derivative)
    return _evaluate(tracks, times, get_method(method), extrapolate)[:4]


def _evaluate(tracks, times, meth: Method, extrapolate: str):
    """:func:`evaluate`'s four arrays, plus whether any baked scale component is exactly 0."""
    times = np.asarray(times, dtype=np.float64)
    n, m = len(tracks), times.size
    if n == 0:  # nothing to evaluate (an animation without tracks)
        return np.zeros((0, m, 3)), np.zeros((0, m, 4)), np.zeros((0, m, 3)), None, False
    keys = build_keys(tracks, euler=meth.needs_euler)
    out_t, out_r, out_s, *out_e = output_buffers((n * m, 3), (n * m, 4), (n * m, 3), *[(n * m, 3)] * meth.produces_euler)
    out_e = out_e[0] if out_e else None
    # overflow to Inf/NaN is refused by _check_finite below, naming the track
    work = Scratch()
    zero_scale = False
    with np.errstate(over="ignore", invalid="ignore"):
        state = meth.prepare(keys)
        check, finite = not meth.finite_output(state), True
        for sl, sub, block, query in _queries(keys, tracks, times, extrapolate):
            outs = out_t[sl], out_r[sl], out_s[sl], None if out_e is None else out_e[sl]
            meth.evaluate(state, query, *outs)
            # checked and made sign-continuous block by block, while the block is in cache
            if check:
                finite = finite and all(_all_finite(a) for a in outs)
            _make_continuous(out_r, sl, m, work, query, meth)
            zero_scale = zero_scale or bool(np.equal(outs[2], 0.0, out=work.get("zero", len(outs[2]), 3, bool)).any())
    if not finite:
        _check_finite(tracks, times, meth, out_t, out_r, out_s, out_e)
    for a in (out_t, out_r, out_s, out_e):
        if a is not None:
            a.setflags(write=False)  # tracks will share these buffers, read-only
    shape = lambda a: None if a is None else a.reshape(n, m, -1)  # noqa: E731
    return shape(out_t), shape(out_r), shape(out_s), shape(out_e), zero_scale


def evaluate_derivative(tracks, times, *, method="slerp", extrapolate: str = "hold", order: int = 1):
    """Time derivatives of ``tracks`` at ``times``, per time code, in the parent frame.

    Parameters
    ----------
    tracks : sequence of Track
    times : ndarray, shape (m,)
    method : str or Method
        A method that implements :meth:`~keybake.methods.base.Method.derivative`.
    extrapolate : {"hold", "loop", "pingpong"}
        Held samples outside a track's keys have zero derivatives; the
        backwards half of pingpong negates the first derivative.
    order : {1, 2}

    Returns
    -------
    linear : ndarray, shape (tracks, m, 3)
        Velocity (order 1) or acceleration (order 2) of the translation.
    angular : ndarray, shape (tracks, m, 3)
        Angular velocity ω (rad per time code) or its derivative, in the
        parent frame: ``dR/dt = [ω]× R``.
    """
    meth = get_method(method)
    if order not in (1, 2) or isinstance(order, bool):
        raise KeybakeError(f"expected a derivative order of 1 or 2, got {order!r}", param="derivative")
    times = np.asarray(times, dtype=np.float64)
    n, m = len(tracks), times.size
    lin, ang = np.zeros((n * m, 3)), np.zeros((n * m, 3))
    if n == 0:
        return lin.reshape(0, m, 3), ang.reshape(0, m, 3)
    keys = build_keys(tracks, euler=meth.needs_euler)
    with np.errstate(over="ignore", invalid="ignore"):
        state = meth.prepare(keys)
        for sl, sub, block, query in _queries(keys, tracks, times, extrapolate):
            try:
                dl, da = meth.derivative(state, query, order)
            except NotImplementedError:
                raise KeybakeError(f"expected a method with derivatives, got {meth.name!r}", param="method") from None
            factor = np.concatenate([_time_factor(sub, t.times[0], t.times[-1], extrapolate, order)
                                     for t in block])[:, None]
            lin[sl], ang[sl] = dl * factor, da * factor
    return lin.reshape(n, m, 3), ang.reshape(n, m, 3)


def _time_factor(t, first, last, mode, order):
    """d(local time)/dt to the power ``order``: 0 where held, −1 on pingpong's way back (order 1)."""
    out = np.ones(t.shape)
    outside = (t < first) | (t > last)
    if mode == "hold" or last <= first:
        out[outside] = 0.0
    elif mode == "pingpong":
        back = outside & (np.mod(t - first, 2.0 * (last - first)) > last - first)
        out[back] = (-1.0) ** order
    return out


def _queries(keys, tracks, times, extrapolate):
    """Per block of :func:`_blocks`: (slice of the flat (tracks × m) output, its sample times, its tracks, Query).

    Held extrapolation of non-decreasing times (every grid bake) brackets a
    block of tracks of two keys or more at once (:func:`build_sorted_query`,
    the same Query bit for bit); its arrays are reused by the next block.
    """
    m = times.size
    sorted_hold = extrapolate == "hold" and bool(np.all(times[1:] >= times[:-1]))
    several = np.diff(keys.offsets) >= 2
    scratch = Scratch()
    for j0, j1, s0, s1 in _blocks(len(tracks), m):
        sub, block = times[s0:s1], tracks[j0:j1]
        if sorted_hold and several[j0:j1].all():
            query = build_sorted_query(keys, sub, j0, j1, scratch)
        else:
            local = [extrapolate_times(sub, t.times[0], t.times[-1], extrapolate) for t in block]
            query = build_query(keys, local, range(j0, j1))
        yield slice(j0 * m + s0, (j1 - 1) * m + s1), sub, block, query


def _make_continuous(out_r, sl: slice, m: int, work: Scratch, query, method: Method) -> None:
    """Sign continuity (``quat_make_continuous`` along each track) of the block ``out_r[sl]``, in place.

    A block is whole tracks, or a slice of one track: then the sample before
    it (already continuous) leads, so the flips match those of the whole track.
    For a method with ``short_arcs`` on a sorted query (:func:`key_crossings`),
    only the pairs of samples across a key can have a negative product: when
    none has, there is nothing to flip and the other pairs are not computed.
    """
    start = sl.start % m
    rows = out_r[sl.start - (start > 0):sl.stop]
    crossings = key_crossings(query)
    if method.short_arcs and crossings is not None:
        after = crossings + (start > 0)
        if start > 0:
            after = np.concatenate([[1], after])
        if not np.any(np.einsum("ij,ij->i", rows[after], rows[after - 1]) < 0.0):
            return
    seq = rows.reshape(-1, m, 4) if start == 0 and len(rows) % m == 0 else rows[None]
    if seq.shape[1] < 2:
        return
    dots = np.einsum("tsi,tsi->ts", seq[:, 1:], seq[:, :-1],
                     out=work.get("dots", seq.shape[0] * (seq.shape[1] - 1)).reshape(seq.shape[0], -1))
    negative = np.less(dots, 0.0, out=work.get("negative", dots.size, dtype=bool).reshape(dots.shape))
    if negative.any():
        quat_make_continuous(seq, axis=1, inplace=True)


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


def _check_finite(tracks, times, method: Method, *arrays) -> None:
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
                f"the {method.name} interpolation overflows (keys too large for this method); "
                f"expected keys whose values stay well inside the range of doubles",
                track=track.label, time=float(t), param="method")


def _warn_dropped_times(times, start: float, end: float) -> None:
    """Nothing dropped silently: name the explicit times outside [start, end] (a warning; --strict: fatal)."""
    given = np.asarray(times, dtype=np.float64).reshape(-1)
    dropped = given[(given < start) | (given > end)]
    if dropped.size:
        fmt = _time_format(dropped[:10], start, end)
        shown = ", ".join(fmt(t) for t in dropped[:10]) + (f" and {dropped.size - 10} more" if dropped.size > 10 else "")
        warn(f"{dropped.size} sample time(s) outside [{fmt(start)}, {fmt(end)}] dropped: {shown}", param="times")


def _time_format(times, start: float, end: float):
    """``{:g}``, or the shortest exact form where ``{:g}`` would print a dropped time as the bound it missed."""
    short = lambda t: f"{t:g}"  # noqa: E731
    if any(short(float(t)) in (short(start), short(end)) for t in times):
        return lambda t: repr(float(t))
    return short


def resample(animation: Animation, fps=None, step=None, times=None, start=None, end=None,
             method="slerp", keep_keys: bool = False, extrapolate: str = "hold",
             max_samples: int = MAX_SAMPLES, max_memory: float | None = MAX_MEMORY,
             bytes_per_sample: float = BYTES_PER_SAMPLE, fidelity_tol=FIDELITY_TOL,
             allow_empty: bool = False) -> Animation:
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
    method : str or Method
        A key of :data:`keybake.methods.METHODS` (or a Method object).
    keep_keys : bool
        Also sample at every original key time inside the range.
    extrapolate : {"hold", "loop", "pingpong"}
    max_samples : int
        Refuse when samples × tracks exceeds this, before allocating.
    max_memory : float, optional
        Refuse (before allocating) when samples × tracks × ``bytes_per_sample``
        exceeds this many bytes; None: no memory guard.
    bytes_per_sample : float
        Peak bytes per sample of the whole job; the default counts only the
        output arrays.  A caller that writes a format passes that format's
        measured cost (:func:`keybake.formats.bytes_per_sample`).
    fidelity_tol : (float, float) or None
        ``(degrees, scene units)``: after baking, each track with a source
        evaluation of its own (``Track.origin``, e.g. USD) is compared with
        it at probe times inside every key interval
        (:mod:`keybake.fidelity`); a track departing by more gets one
        warning.  None skips the check.
    allow_empty : bool
        Bake an animation without tracks (else refused: a bake of nothing
        is almost always a wrong file or selection).

    Returns
    -------
    Animation
        Every track sampled at the same times; start/end = the sample range
        (the range's end is always a sample, even off the grid); the bake
        rate ``fps``, when given, as ``frames_per_second``; timing and
        metadata of the source kept, plus the fidelity figures under
        ``metadata[keybake.fidelity.FIDELITY_KEY]``.
    """
    if times is not None and (fps is not None or step is not None):
        raise KeybakeError("expected only one of {times}, {fps} and {step}, got more", param="times",
                           mentions=("times", "fps", "step"))
    meth = get_method(method)
    tol = parse_fidelity_tol(fidelity_tol) if fidelity_tol is not None else None
    if not animation.tracks and not allow_empty:
        raise KeybakeError("expected at least one animated track to bake, got none (no animated transform in "
                           "the input, or the selection matched none)", file=animation.source_path,
                           param="allow_empty")
    start, end = _range(animation, start, end)
    delta, rate = (None, None) if times is not None else _step(animation, fps, step)
    key_times = np.concatenate([t.times for t in animation.tracks]) if keep_keys and animation.tracks else None
    samples = sample_times(start=start, end=end, step=delta, rate=rate, times=times, key_times=key_times,
                           tracks=len(animation.tracks), max_samples=max_samples, max_memory=max_memory,
                           bytes_per_sample=bytes_per_sample)
    if samples.size == 0:
        raise KeybakeError(f"expected at least one sample time inside [{start:g}, {end:g}], got none", param="times")
    if times is not None:
        _warn_dropped_times(times, start, end)
    tracks = animation.tracks
    try:
        t, r, s, e, zero_scale = _evaluate(tracks, samples, meth, extrapolate)
    except KeybakeError as err:  # a track's keys are at fault: name their file
        raise err.with_context(file=animation.source_path)
    samples = np.array(samples, dtype=np.float64)
    samples.setflags(write=False)
    # evaluate() refused NaN/Inf already; a scale through zero or a method
    # that does not guarantee unit quaternions goes through the validating constructor.
    trusted = meth.trusted and not zero_scale
    baked = tuple(
        (Track.from_computed(track, samples, t[j], r[j], s[j], euler=_euler(e, j, track)) if trusted else
         track.with_keys(samples, t[j], r[j], s[j], euler=_euler(e, j, track)))
        for j, track in enumerate(tracks)
    )
    metadata = dict(animation.metadata)
    if tol is not None:
        metadata[FIDELITY_KEY] = check_fidelity(tracks, meth.name, start=start, end=end, extrapolate=extrapolate,
                                                tol=tol, evaluate=evaluate)
    timing = {} if fps is None else {"frames_per_second": float(fps)}
    return animation.replace(tracks=baked, start_time_code=float(samples[0]), end_time_code=float(samples[-1]),
                             metadata=metadata, **timing)


def _euler(e, j, track):
    """Track j's baked Euler angles, kept only for a track with an authored Euler order."""
    return None if e is None or track.euler_order is None else e[j]
