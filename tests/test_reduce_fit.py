"""keybake.reduce_fit: the kept keys' values against numpy's own least squares, and what reduce does with them."""
from __future__ import annotations

import numpy as np

import keybake
from keybake.methods import build_keys
from keybake.model import Track
from keybake.reduce import reduce_with_report
from keybake.reduce_fit import fit_values


def _design(times, kept):
    """The dense design matrix of linear interpolation between the kept times, written here from its definition."""
    a = np.zeros((len(times), len(kept)))
    for i, t in enumerate(times):
        j = min(np.searchsorted(kept, t, side="right") - 1, len(kept) - 2)
        u = (t - kept[j]) / (kept[j + 1] - kept[j])
        a[i, j], a[i, j + 1] = 1 - u, u
    return a


def test_fitted_values_are_numpys_least_squares_per_component_for_each_track():
    rng = np.random.default_rng(3)
    tracks = []
    for k in range(3):
        times = np.sort(rng.uniform(0, 10, 40))
        ang = 0.3 * np.sin(times + k)
        rot = np.stack([np.cos(ang / 2), np.sin(ang / 2), 0 * ang, 0 * ang], axis=1)
        tracks.append(Track(name=f"/t{k}", times=times, translation=np.stack([times ** 2, np.sin(times), 0 * times], 1),
                            rotation=rot, scale=1 + 0.1 * np.stack([np.cos(times)] * 3, 1)))
    keys = build_keys(tracks, euler=False)
    keep = np.zeros(len(keys.times), bool)
    for lo, hi in zip(keys.offsets[:-1], keys.offsets[1:]):
        keep[lo:hi:7] = True
        keep[hi - 1] = True
    fit = np.array([True, False, True])
    out = fit_values(keys, keep, fit)
    for j, tr in enumerate(tracks):
        lo, hi = keys.offsets[j], keys.offsets[j + 1]
        kept = np.flatnonzero(keep[lo:hi])
        if not fit[j]:
            for name in ("translation", "rotation", "scale"):
                np.testing.assert_array_equal(getattr(out, name)[lo:hi], getattr(keys, name)[lo:hi])
            continue
        a = _design(tr.times, tr.times[kept])
        for name, width in (("translation", 3), ("scale", 3), ("rotation", 4)):
            want = np.linalg.lstsq(a, getattr(keys, name)[lo:hi], rcond=None)[0]
            if name == "rotation":
                want /= np.linalg.norm(want, axis=1, keepdims=True)
            np.testing.assert_allclose(getattr(out, name)[lo + kept], want, rtol=0, atol=1e-9)
        dropped = np.flatnonzero(~keep[lo:hi])  # the dropped keys keep the input's values
        np.testing.assert_array_equal(out.translation[lo + dropped], keys.translation[lo + dropped])


def test_reduce_may_move_values_off_the_input_but_keeps_its_times_and_the_bound():
    times = np.arange(200.0)
    x = np.stack([0.01 * (times - 100) ** 2, 5 * np.sin(times / 15), 0 * times], axis=1)
    anim = keybake.Animation(tracks=[Track(name="/a", times=times, translation=x, rotation=np.tile([1.0, 0, 0, 0], (200, 1)))],
                             metadata={"metersPerUnit": 0.01})
    rep = reduce_with_report(anim, tolerance=0.05, shell=3.0)
    out = rep.animation.tracks[0]
    assert np.isin(out.times, times).all() and 2 < out.key_count < 200
    # an independent check of the bound: np.interp of the kept values at every input time and midpoint
    t = np.union1d(times, times[:-1] + 0.5)
    ref = np.stack([np.interp(t, times, x[:, i]) for i in range(3)], 1)
    got = np.stack([np.interp(t, out.times, out.translation[:, i]) for i in range(3)], 1)
    assert np.linalg.norm(got - ref, axis=1).max() <= 0.05
    assert not np.array_equal(out.translation, x[np.isin(times, out.times)])  # the values were fitted
