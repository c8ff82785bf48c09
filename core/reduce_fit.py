"""Key values fitted to the input between the kept key times (for :func:`keybake.reduce`).

Greedy reduction keeps a subset of the input's keys with their input
values, so each segment's chord passes through two points of the curve and
its whole error lies on one side.  Moving the kept keys' values off the
curve, towards the bulge of the segments around them, spreads the error on
both sides: the same keys then stay further inside the bound, and the
search can reach further.  The values are a least-squares fit, per channel
component, of the kept keys under linear interpolation between them to
every input key — one block-tridiagonal system for all tracks of a level
(:func:`fit_values`).  The fit is a proposal: :func:`keybake.reduce_repair.repair`
measures the result with the real method, and keys are put back with
their input values wherever it is beyond the bound.
"""
from __future__ import annotations

import numpy as np

from .methods import Keys
from .methods.spline_support import RaggedBlockTridiagonal

__all__ = ["fit_values", "refine", "fits"]


def fit_values(keys: Keys, keep, fit_tracks) -> Keys:
    """``keys`` with the kept keys' values of tracks ``fit_tracks`` (tracks,) bool least-squares fitted.

    For each input key i of a fitted track, bracketed by kept keys ``a < b``
    at ``u = (t_i - t_a) / (t_b - t_a)``, the fit minimises
    ``Σ_i |(1 - u) v_a + u v_b - y_i|²`` over the kept values ``v`` of
    translation, rotation (components, renormalised after; the track's
    rotations are sign-continuous) and scale, each component on its own.
    Tracks with fewer than two kept keys keep their values.

    Returns
    -------
    Keys
        The same arrays, the fitted tracks' kept rows replaced.
    """
    track_of = np.repeat(np.arange(len(keys.offsets) - 1), np.diff(keys.offsets))
    kept = np.flatnonzero(keep)
    per_track = np.bincount(track_of[kept], minlength=len(keys.offsets) - 1)
    fit = fit_tracks & (per_track >= 2)
    kept = kept[fit[track_of[kept]]]
    if kept.size == 0:
        return keys
    samples = np.flatnonzero(fit[track_of])
    # bracket every sample by the kept keys of its own track: s is the position in ``kept`` of key a
    s = np.searchsorted(kept, samples, side="right") - 1
    last = np.searchsorted(kept, keys.offsets[1:][track_of[samples]] - 1)  # position of the track's last kept key
    s = np.minimum(s, last - 1)
    ta, tb = keys.times[kept[s]], keys.times[kept[s + 1]]
    u = (keys.times[samples] - ta) / (tb - ta)
    y = np.concatenate([keys.translation[samples], keys.rotation[samples], keys.scale[samples]], axis=1)
    v = _solve(s, u, y, len(kept), track_of[kept])
    translation, rotation, scale = keys.translation.copy(), keys.rotation.copy(), keys.scale.copy()
    translation[kept], scale[kept] = v[:, :3], v[:, 7:]
    rotation[kept] = v[:, 3:7] / np.linalg.norm(v[:, 3:7], axis=1, keepdims=True)
    return Keys(keys.times, translation, rotation, scale, keys.euler, keys.order, keys.offsets, keys.tracks)


def _solve(s, u, y, m, track_of_kept) -> np.ndarray:
    """Least-squares values (m, w) of the kept keys: the normal equations, tridiagonal per track.

    The design matrix has two entries per sample, ``1 - u`` at key a and
    ``u`` at key b; its normal matrix couples only neighbouring kept keys of
    one track, so each track is one tridiagonal system (solved together,
    :class:`RaggedBlockTridiagonal`).  Every kept key is a sample of its own
    (u = 0, or u = 1 for a track's last), so the diagonal is at least 1 and
    dominates: the systems are regular.
    """
    v = 1.0 - u
    diag = np.bincount(s, v * v, minlength=m) + np.bincount(s + 1, u * u, minlength=m)
    off = np.bincount(s, u * v, minlength=m)  # row r with r + 1 (zero across tracks: a and b share a track)
    rhs = np.stack([np.bincount(s, v * col, minlength=m) + np.bincount(s + 1, u * col, minlength=m)
                    for col in y.T], axis=1)
    lower = np.zeros(m)
    lower[1:] = off[:-1]
    starts = np.flatnonzero(np.r_[True, track_of_kept[1:] != track_of_kept[:-1]])
    sizes = np.diff(np.r_[starts, m])
    system = RaggedBlockTridiagonal(lower[:, None, None], diag[:, None, None], off[:, None, None], starts, sizes)
    return system.solve(rhs[:, None, :])[:, 0, :]


#: A track whose kept input values are within this share of its budget is exact already: it is not fitted.
EXACT = 1e-6


def fits(method, track) -> bool:
    """Whether ``track``'s kept values may be fitted under ``method``: the fit models the value between two
    keys as linear, which is the methods of continuity 0 (slerp, nlerp, screw; their result is measured
    anyway); not a method reading Euler angles, nor a track with authored ones (they would disagree)."""
    return method.continuity == 0 and not method.needs_euler and track.euler is None


def refine(level, keep, merge, track_errors) -> np.ndarray:
    """Fit the kept values (:func:`fit_values`) of every track but those its input values fit already
    (``track_errors`` within :data:`EXACT` of the budget, measured with the method: a constant or
    linear track stays bit for bit), drop the kept keys the fitted neighbours make redundant (``merge``,
    one pass), fit again.  ``level`` then holds the fitted keys (``fitted``, ``input_keys``); where a
    fitted value breaks the bound, :func:`keybake.reduce_repair.repair` gives it its input value back.
    Returns the keys kept."""
    fit = np.array([fits(level.method, t) for t in level.tracks], dtype=bool)
    if fit.any():
        fit &= track_errors(level, keep, at_most=9) > EXACT * level.budget  # a look is enough to tell
    if not fit.any():
        return keep
    level.input_keys, level.fitted = level.keys, fit
    level.keys = fit_values(level.input_keys, keep, fit)
    merged = merge(level, keep, stuck=~fit[level.track_of])
    changed = np.zeros(len(fit), bool)
    changed[np.unique(level.track_of[merged != keep])] = True
    if changed.any():  # fit again only the tracks the merge changed
        refit = fit_values(level.input_keys, merged, changed)
        rows = changed[level.track_of]
        for name in ("translation", "rotation", "scale"):
            getattr(level.keys, name)[rows] = getattr(refit, name)[rows]
    return merged
