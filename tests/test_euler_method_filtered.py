"""``--method euler`` on quaternion keys uses filtered angles (issue 9 §3/§5): no jump to the twin solution.

Oracle: scipy's rotations about Y (a single-axis turn is linear in its angle).
"""
from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

import keybake


def test_euler_method_on_quaternions_through_the_gimbal_middle_angle():
    angles = np.array([0.0, 80.0, 100.0, 120.0])  # about Y: XYZ angles pass the ±90° middle-angle limit
    q = Rotation.from_euler("y", angles[:, None], degrees=True).as_quat()[:, [3, 0, 1, 2]]
    anim = keybake.Animation(tracks=[keybake.Track(name="/A", times=[0.0, 1.0, 2.0, 3.0], rotation=q)])
    times = np.array([0.5, 1.5, 2.5])
    baked = keybake.resample(anim, method="euler", times=times, fidelity_tol=None)
    want = Rotation.from_euler("y", np.interp(times, [0, 1, 2, 3], angles)[:, None], degrees=True)
    got = Rotation.from_quat(baked.tracks[0].rotation[:, [1, 2, 3, 0]])
    assert np.degrees((want.inv() * got).magnitude()).max() < 1e-9
