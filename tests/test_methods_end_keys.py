"""Every method lands on the last key bit for bit (u = 1), even where a0 + (a1 − a0) would not round to a1."""
from __future__ import annotations

import numpy as np
import pytest

import keybake
from keybake.model import Animation, Track

KEYED = ["slerp", "nlerp", "screw", "dlb", "euler", "step", "cubic", "squad", "screw-spline"]


@pytest.mark.parametrize("method", KEYED)
def test_last_key_and_hold_past_it_are_the_key_exactly(method):
    last_t, last_s = np.array([1.23456789e-4, -3.0e-17, 7.0]), np.array([1e-39, 1.0, 3.3])
    track = Track(name="/A", times=[0.0, 1.0, 2.0], translation=[[0.7, 0.1, 0.0], [0.3, 0.2, 1.0], last_t],
                  scale=[[1.0, 1.0, 1.0], [0.5, 2.0, 3.0], last_s],
                  rotation=[[1, 0, 0, 0], [0.8, 0.6, 0, 0], [0.6, 0, 0.8, 0]])
    t, r, s, _ = keybake.evaluate([track], np.array([2.0, 2.5]), method=method)
    for row in (0, 1):  # at the last key, and held after it
        assert t[0, row].tolist() == last_t.tolist()
        assert s[0, row].tolist() == last_s.tolist()
        assert abs(abs(float(r[0, row] @ track.rotation[2])) - 1.0) < 1e-15


def test_a_bake_ending_on_a_tiny_scale_reads_back():
    track = Track(name="/A", times=[0.0, 1.0], scale=[[1.0, 1.0, 1.0], [1e-39, 1.0, 1.0]])
    baked = keybake.resample(Animation(tracks=[track]), step=0.5)
    assert baked.tracks[0].scale[-1, 0] == 1e-39


@pytest.mark.parametrize("method", ["cubic", "squad", "screw-spline"])
def test_keys_an_ulp_apart_still_bake_unit_rotations_ending_on_the_last_key(method):
    """Found by fuzzing: a 2.2e-16 s interval gives rates of 1e16 rad/s, whose polynomial terms cancel."""
    import warnings

    last = np.array([0.0, 0.0, -0.8, -0.6])
    track = Track(name="/T", times=[1.0, np.nextafter(1.0, 2.0), 2.0],
                  rotation=[[0, 0, 0, 1], [0, 0, 0.8, 0.6], last])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # an unconverged spline solve warns; the values are what is tested
        t, r, s, _ = keybake.evaluate([track], np.linspace(1.0, 2.0, 41), method=method)
    assert np.allclose(np.linalg.norm(r[0], axis=1), 1.0, atol=1e-12)
    assert abs(abs(float(r[0, -1] @ last)) - 1.0) < 1e-15
