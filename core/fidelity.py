"""Fidelity check: does a bake follow what the source itself plays between keys?

Every bake evaluates the chosen method and the source's own evaluation
(``Track.origin``, e.g. OpenUSD's ``GetLocalTransformation``) at probe times
inside each key interval and reports, per track, the worst deviation in
degrees (rotation) and scene units (translation; scale differences are
counted in the same unit-less figure).  A track beyond the tolerance gets
one :class:`~keybake.errors.KeybakeWarning`.

Probe times
-----------
Each key interval ``[k_i, k_i+1]`` is probed at the fractions
:data:`PROBE_FRACTIONS`: the quarter points and midpoint, plus the two
golden-section points (on a track of more than
:data:`MAX_PROBED_INTERVALS` intervals, that many: half evenly spread, half
where the keys change most).  The latter matter: a 1440° spin between two keys is
at a whole number of turns at every quarter point, and would pass unseen.

Tracks without an origin (JSON, whose source defines no interpolation
beyond keybake's own slerp) are not probed.  ``method="source"`` is exact by
construction and reported as deviation 0 without probing, and so is a
track whose origin declares that it plays exactly as the bake's method
(``origin.plays_as``, e.g. a USD prim of translate / orient / scale ops,
which OpenUSD lerps and slerps as ``slerp`` does) under held
extrapolation.

The figures are returned by :func:`measure_fidelity` and stored by the
resampler in the baked Animation's ``metadata[FIDELITY_KEY]``::

    {"method": "slerp", "tolerance": {"deg": 0.01, "units": 1e-4},
     "tracks": [{"track": "/Top", "probes": 5, "maxRotDeg": 179.9,
                 "maxPos": 0.0, "maxScale": 0.0, "time": 74.0,
                 "exceeds": true}, ...]}

Conventions: quaternions w first; times are time codes.
"""
from __future__ import annotations

import numpy as np

from .errors import KeybakeError, warn
from .quaternion import quat_angle, quat_multiply

__all__ = ["FIDELITY_KEY", "FIDELITY_TOL", "PROBE_FRACTIONS", "probe_times", "transform_deviation",
           "measure_fidelity", "check_fidelity", "parse_fidelity_tol", "MAX_PROBED_INTERVALS"]

#: Key of the fidelity figures in a baked Animation's ``metadata``.
FIDELITY_KEY = "keybake:fidelity"
#: Default tolerance: (degrees, scene units).
FIDELITY_TOL = (0.01, 1e-4)
#: At most this many key intervals of a track are probed (half evenly spread,
#: half where the keys change most), bounding the calls into the source.
MAX_PROBED_INTERVALS = 64
#: Where each key interval is probed (fractions of the interval).
PROBE_FRACTIONS = np.array([0.25, (3.0 - 5.0 ** 0.5) / 2.0, 0.5, (5.0 ** 0.5 - 1.0) / 2.0, 0.75])


def parse_fidelity_tol(value) -> tuple[float, float]:
    """``(deg, units)`` from a pair or ``"DEG,UNITS"`` text; both finite and >= 0."""
    if isinstance(value, str):
        parts = value.split(",")
    else:
        parts = list(value) if value is not None else []
    try:
        deg, units = (float(p) for p in parts)
    except (TypeError, ValueError):
        raise KeybakeError(f"expected two numbers DEG,UNITS, got {value!r}", param="fidelity_tol") from None
    if not (np.isfinite(deg) and np.isfinite(units) and deg >= 0 and units >= 0):
        raise KeybakeError(f"expected finite numbers >= 0, got {deg:g},{units:g}", param="fidelity_tol")
    return deg, units


def probe_times(key_times, start=None, end=None, max_intervals: int | None = None, change=None) -> np.ndarray:
    """Probe times (p,) inside each interval of ``key_times`` (n,), kept inside [start, end].

    ``max_intervals`` bounds the cost on long tracks (each probe is one call
    into the source, e.g. OpenUSD): beyond it, half of that many intervals
    evenly spread over the track are probed, and the other half are the
    intervals of largest ``change`` (n - 1,) between their keys, where a
    method is likeliest to depart.
    """
    k = np.asarray(key_times, dtype=np.float64).reshape(-1)
    if k.size < 2:
        return np.zeros(0)
    lo, width = k[:-1], np.diff(k)
    if max_intervals is not None and lo.size > max_intervals:
        half = max(max_intervals // 2, 1)
        pick = np.linspace(0, lo.size - 1, half).round().astype(np.intp)
        if change is not None:
            pick = np.concatenate([pick, np.argsort(np.asarray(change))[-half:]])
        pick = np.unique(pick)
        lo, width = lo[pick], width[pick]
    t = (lo[:, None] + PROBE_FRACTIONS[None, :] * width[:, None]).reshape(-1)
    keep = np.ones(t.shape, bool)
    if start is not None:
        keep &= t >= start
    if end is not None:
        keep &= t <= end
    return t[keep]


def _align_mirror(rotation, scale, like_scale):
    """``rotation``, ``scale`` re-expressed with the mirror axis of ``like_scale``.

    ``R·diag(s)`` is also ``(R·F)·diag(F·s)`` for F flipping two axes (a
    half turn about the third); decompositions may pick either, so a
    comparison first brings both to the same sign pattern.
    """
    flip = np.signbit(scale) != np.signbit(like_scale)
    two = flip.sum(axis=1) == 2
    if not two.any():
        return rotation, scale
    half_turn = np.zeros((int(two.sum()), 4))
    half_turn[np.arange(half_turn.shape[0]), 1 + np.argmin(flip[two], axis=1)] = 1.0
    rotation = rotation.copy()
    scale = scale.copy()
    rotation[two] = quat_multiply(rotation[two], half_turn)
    scale[two] = np.where(flip[two], -scale[two], scale[two])
    return rotation, scale


def transform_deviation(a, b):
    """Per-sample deviation of transforms ``a`` from ``b``.

    Parameters
    ----------
    a, b : tuple of ndarray
        ``(translation (m, 3), rotation (m, 4) w first, scale (m, 3))``.

    Returns
    -------
    rot_deg, pos, scale : ndarray, shape (m,)
        Rotation angle between them (degrees, sign-blind), translation
        distance (scene units), largest absolute scale difference.
    """
    ta, ra, sa = (np.asarray(x, dtype=np.float64) for x in a)
    tb, rb, sb = (np.asarray(x, dtype=np.float64) for x in b)
    rb, sb = _align_mirror(rb, sb, sa)
    rot = np.degrees(quat_angle(ra, rb))
    pos = np.linalg.norm(ta - tb, axis=1)
    scale = np.abs(sa - sb).max(axis=1)
    return rot, pos, scale


def _key_change(members):
    """(n - 1,) the largest key-to-key change (rotation radians + translation + scale) over tracks sharing key times."""
    if members[0].key_count < 2:
        return None
    change = None
    for t in members:
        c = (quat_angle(t.rotation[:-1], t.rotation[1:]) + np.linalg.norm(np.diff(t.translation, axis=0), axis=1)
             + np.abs(np.diff(t.scale, axis=0)).max(axis=1))
        change = c if change is None else np.maximum(change, c)
    return change


def _entry(track, probes, rot, pos, scale, tol) -> dict:
    if probes.size == 0:
        return {"track": track.label, "probes": 0, "maxRotDeg": 0.0, "maxPos": 0.0, "maxScale": 0.0,
                "time": None, "exceeds": False}
    over = np.maximum(rot / max(tol[0], 1e-300), np.maximum(pos, scale) / max(tol[1], 1e-300))
    worst = int(np.argmax(over))
    exceeds = bool(rot.max() > tol[0] or pos.max() > tol[1] or scale.max() > tol[1])
    return {"track": track.label, "probes": int(probes.size), "maxRotDeg": float(rot.max()),
            # the worst probe's time, to 4 decimals: a location for messages, not a figure
            "maxPos": float(pos.max()), "maxScale": float(scale.max()), "time": round(float(probes[worst]), 4),
            "exceeds": exceeds}


def measure_fidelity(tracks, method, *, start=None, end=None, extrapolate: str = "hold",
                     tol=FIDELITY_TOL, evaluate=None) -> list:
    """Worst deviation of ``method`` from each track's own source evaluation.

    Parameters
    ----------
    tracks : sequence of Track
        The *source* tracks (keys and ``origin``).
    method : str
        The bake's method name.
    start, end : float, optional
        The bake's range; probes outside it are not taken.
    extrapolate : str
    tol : (float, float)
        (degrees, scene units), for the ``exceeds`` flag.
    evaluate : callable, optional
        ``evaluate(tracks, times, method=, extrapolate=)``; default
        :func:`keybake.resample.evaluate`.

    Returns
    -------
    list of dict
        One entry per track with an origin (see the module docstring).
    """
    if evaluate is None:
        from .resample import evaluate
    tol = parse_fidelity_tol(tol)
    out = []
    groups: dict = {}
    name = getattr(method, "name", method)
    for track in tracks:
        if track.origin is None:
            continue
        exact = name == "source" or (extrapolate == "hold" and getattr(track.origin, "plays_as", None) == name)
        groups.setdefault((exact, track.times.tobytes()), []).append(track)
    for (exact, _), members in groups.items():
        probes = probe_times(members[0].times, start, end, MAX_PROBED_INTERVALS, _key_change(members))
        if exact or probes.size == 0:  # exact by construction: deviation 0 at every probe, none evaluated
            zeros = np.zeros(probes.size)
            out.extend(_entry(t, probes, zeros, zeros, zeros, tol) for t in members)
            continue
        mt, mr, ms, _ = evaluate(members, probes, method=method, extrapolate=extrapolate)
        for j, track in enumerate(members):
            src = track.origin.evaluate(probes)
            rot, pos, scale = transform_deviation((mt[j], mr[j], ms[j]), src)
            out.append(_entry(track, probes, rot, pos, scale, tol))
    return out


def _fig(x: float) -> str:
    """A deviation for a message: 4 significant digits, rounding noise (< 1e-12) shown as 0."""
    return f"{x:.4g}" if x >= 1e-12 else "0"


def _file_of(track):
    return getattr(track.origin, "file", None)


def check_fidelity(tracks, method, *, start=None, end=None, extrapolate: str = "hold",
                   tol=FIDELITY_TOL, evaluate=None) -> dict:
    """:func:`measure_fidelity`, warning once per track beyond ``tol``.

    Returns the report stored under :data:`FIDELITY_KEY`.
    """
    tol = parse_fidelity_tol(tol)
    entries = measure_fidelity(tracks, method, start=start, end=end, extrapolate=extrapolate, tol=tol,
                               evaluate=evaluate)
    by_label = {t.label: t for t in tracks}
    for e in entries:
        if e["exceeds"]:
            warn(f"{method} departs from the source's own interpolation by {_fig(e['maxRotDeg'])} deg / "
                 f"{_fig(max(e['maxPos'], e['maxScale']))} units (use method source to follow it)",
                 file=_file_of(by_label[e["track"]]), track=e["track"], time=e["time"], param="method")
    return {"method": method, "tolerance": {"deg": tol[0], "units": tol[1]}, "tracks": entries}
