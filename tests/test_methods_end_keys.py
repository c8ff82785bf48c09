"""Every method lands on the last key bit for bit (u = 1), even where a0 + (a1 − a0) would not round to a1."""
from __future__ import annotations

import numpy as np
import pytest

import keybake
from keybake.model import Animation, Track

LINEAR_KEYED = ["slerp", "nlerp", "screw", "dlb", "euler", "step"]


@pytest.mark.parametrize("method", LINEAR_KEYED)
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
