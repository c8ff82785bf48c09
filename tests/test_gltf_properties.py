"""Hypothesis: any keybake animation written as glTF reads back with the same names,
parents and keys, within float32 (the glTF storage type)."""
from __future__ import annotations

import os
import tempfile
import warnings

import numpy as np
from hypothesis import given, settings, strategies as st

import keybake
from keybake.errors import KeybakeWarning
from helpers import tracks_strategy

NAMES = ["/A", "/A/B", "/A/B/C", "/D"]
PARENTS = {"/A": None, "/A/B": "/A", "/A/B/C": "/A/B", "/D": None}


@settings(max_examples=40, deadline=None)
@given(st.lists(tracks_strategy(), min_size=1, max_size=4), st.sampled_from([".gltf", ".glb"]),
       st.sampled_from([24.0, 30.0, 60.0]))
def test_written_gltf_reads_back_the_same_keys(raw, ext, tcps):
    names = NAMES[:len(raw)]
    shift = min(0.0, min(float(r["times"][0]) for r in raw))  # time codes; glTF times are >= 0: the writer shifts
    tracks = [keybake.Track(name=n, parent=PARENTS[n] if PARENTS[n] in names else None, **r)
              for n, r in zip(names, raw)]
    anim = keybake.Animation(tracks=tracks, time_codes_per_second=tcps, frames_per_second=tcps)
    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, "out" + ext)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", KeybakeWarning)
            keybake.save(anim, path)
            back = keybake.load(path, tcps=tcps)
    assert [(t.name, t.parent) for t in back.tracks] == [(t.name, t.parent) for t in tracks]
    for a, b in zip(tracks, back.tracks):
        np.testing.assert_allclose(b.times, a.times - shift, rtol=2e-7, atol=2e-6 * tcps)
        np.testing.assert_allclose(b.translation, a.translation, rtol=1e-6, atol=1e-6)
        np.testing.assert_allclose(b.scale, a.scale, rtol=1e-6, atol=1e-6)
        dot = np.abs(np.sum(a.rotation * b.rotation, axis=1))
        assert np.all(dot >= 1 - 1e-6)
