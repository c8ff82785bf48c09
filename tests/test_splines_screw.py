"""``screw-spline``: reproduces a single screw motion (pytransform3d ScLERP as
the oracle), passes through its keys, keeps a hinged lid on its circle, and
its rotation is scipy's RotationSpline."""
from __future__ import annotations

import os

import numpy as np
import pytransform3d.transformations as pt
from hypothesis import given, settings
from scipy.spatial.transform import Rotation, RotationSpline

import keybake
from helpers import FIXTURES, make_track, tracks_strategy
from splinehelpers import derivative, sample


def _pose(rng):
    q = Rotation.random(random_state=int(rng.integers(1 << 30))).as_quat(scalar_first=True)
    return np.r_[rng.normal(size=3) * 3, q]


def _screw_track(pq0, pq1, times):
    """Keys on ScLERP(pq0, pq1, (t − t0)/(t_end − t0)) at the given (uneven) times, by pytransform3d."""
    d0, d1 = pt.dual_quaternion_from_pq(pq0), pt.dual_quaternion_from_pq(pq1)
    u = (times - times[0]) / (times[-1] - times[0])
    pqs = np.array([pt.pq_from_dual_quaternion(pt.dual_quaternion_sclerp(d0, d1, x)) for x in u])
    return make_track(dict(times=times, translation=pqs[:, :3], rotation=pqs[:, 3:])), d0, d1


def _check_screw(pq0, pq1, times):
    tr, d0, d1 = _screw_track(pq0, pq1, times)
    ts = np.linspace(times[0], times[-1], 301)
    t, r, _ = sample("screw-spline", [tr], ts)
    u = (ts - times[0]) / (times[-1] - times[0])
    ref = np.array([pt.pq_from_dual_quaternion(pt.dual_quaternion_sclerp(d0, d1, x)) for x in u])
    assert np.abs(t[0] - ref[:, :3]).max() <= 1e-9
    angle = (Rotation.from_quat(r[0], scalar_first=True) * Rotation.from_quat(ref[:, 3:], scalar_first=True).inv()).magnitude()
    assert angle.max() <= 1e-9


def test_screw_spline_reproduces_one_screw_motion_at_uneven_times():
    rng = np.random.default_rng(7)
    times = np.array([0.0, 0.4, 3.1, 3.5, 8.0, 9.0, 15.5])
    for _ in range(5):
        pq0, pq1 = _pose(rng), _pose(rng)
        if pq0[3:] @ pq1[3:] < 0:
            pq1[3:] *= -1  # the short screw; keys are made sign-continuous anyway
        _check_screw(pq0, pq1, times)


def test_screw_spline_reproduces_a_pure_translation_and_a_pure_rotation():
    times = np.array([0.0, 1.0, 1.5, 6.0])
    _check_screw(np.r_[0, 0, 0, 1, 0, 0, 0], np.r_[3, -2, 5, 1, 0, 0, 0], times)
    axis = np.array([0.0, 1.0, 0.0])
    q = np.r_[np.cos(1.2), np.sin(1.2) * axis]
    _check_screw(np.r_[1, 2, 3, 1, 0, 0, 0], np.r_[1, 2, 3, q], times)


@settings(max_examples=30, deadline=None)
@given(tracks_strategy(min_keys=1, max_keys=7))
def test_screw_spline_passes_through_every_key(d):
    tr = make_track(d)
    t, r, s = sample("screw-spline", [tr], tr.times)
    assert np.abs(t[0] - tr.translation).max() <= 1e-12 * max(1.0, np.abs(tr.translation).max())
    assert np.abs(np.abs(np.sum(r[0] * tr.rotation, axis=1)) - 1).max() <= 1e-12
    assert np.abs(s[0] - tr.scale).max() <= 1e-12 * max(1.0, np.abs(tr.scale).max())


def _far_corner_radius_error(method):
    """The pivot fixture: the door turns about the vertical line through x = 3
    (translate (2,0,0), pivot (1,0,0)); the panel's far corner (-0.5, 0.5, 0.5)
    is 1.5 from the pivot along x and 0.5 along z, so its circle has radius √2.5
    and height 0.5."""
    anim = keybake.load(os.path.join(FIXTURES, "usd", "pivot.usda"))
    door = anim.tracks[0]
    ts = np.linspace(door.times[0], door.times[-1], 2001)
    t, r, _ = sample(method, [door], ts)
    corner = Rotation.from_quat(r[0], scalar_first=True).apply([-0.5, 0.5, 0.5]) + t[0]
    radius = np.hypot(corner[:, 0] - 3.0, corner[:, 2])
    return max(np.abs(radius - np.sqrt(2.5)).max(), np.abs(corner[:, 1] - 0.5).max())


def test_pivot_hinge_far_corner_stays_on_its_circle_under_screw_spline_not_cubic():
    assert _far_corner_radius_error("screw-spline") <= 1e-9
    assert _far_corner_radius_error("cubic") > 1e-2  # translation splined apart from rotation leaves the arc


def test_screw_spline_rotation_is_scipy_rotation_spline():
    """The real part of the dual computation is the rotation spline itself."""
    rng = np.random.default_rng(4)
    n = 9
    times = np.cumsum(rng.uniform(0.5, 4, n))
    rots = [Rotation.from_rotvec(rng.normal(size=3))]
    for step in Rotation.from_rotvec(rng.normal(size=(n - 1, 3)) * 0.6):  # a random walk, steps ~60°
        rots.append(rots[-1] * step)
    rots = Rotation.concatenate(rots)
    tr = make_track(dict(times=times, rotation=rots.as_quat(scalar_first=True), translation=rng.normal(size=(n, 3))))
    ts = np.linspace(times[0], times[-1], 500)
    _, r, _ = sample("screw-spline", [tr], ts)
    ref = RotationSpline(times, rots)(ts)
    assert (Rotation.from_quat(r[0], scalar_first=True) * ref.inv()).magnitude().max() <= 1e-8


def test_screw_spline_derivatives_match_finite_differences_of_its_samples():
    rng = np.random.default_rng(8)
    n = 7
    times = np.cumsum(rng.uniform(0.5, 3, n))
    tr = make_track(dict(times=times, rotation=Rotation.random(n, random_state=3).as_quat(scalar_first=True),
                         translation=rng.normal(size=(n, 3)) * 3))
    ts = np.linspace(times[0] + 0.1, times[-1] - 0.1, 60)
    h = 1e-5
    (tp, rp, _), (tm, rm, _) = sample("screw-spline", [tr], ts + h), sample("screw-spline", [tr], ts - h)
    lin, ang = derivative("screw-spline", [tr], ts, 1)
    spatial = (Rotation.from_quat(rp[0], scalar_first=True) * Rotation.from_quat(rm[0], scalar_first=True).inv())
    np.testing.assert_allclose(lin[0], (tp[0] - tm[0]) / (2 * h), atol=1e-7)
    np.testing.assert_allclose(ang[0], spatial.as_rotvec() / (2 * h), atol=1e-7)
    (lp, ap), (lm, am) = derivative("screw-spline", [tr], ts + h, 1), derivative("screw-spline", [tr], ts - h, 1)
    lin2, ang2 = derivative("screw-spline", [tr], ts, 2)
    np.testing.assert_allclose(lin2[0], (lp[0] - lm[0]) / (2 * h), atol=1e-6)
    np.testing.assert_allclose(ang2[0], (ap[0] - am[0]) / (2 * h), atol=1e-6)


def test_pivot_hinge_baked_to_usd_by_the_cli_keeps_the_corner_on_its_circle(tmp_path):
    """End to end: keybake resample pivot.usda --method screw-spline, then OpenUSD evaluates the baked
    file's local transforms; the far corner stays on its circle there too."""
    from click.testing import CliRunner
    from pxr import Gf, Usd, UsdGeom

    from keybake.cli.main import cli

    out = tmp_path / "baked.usda"
    res = CliRunner().invoke(cli, ["resample", os.path.join(FIXTURES, "usd", "pivot.usda"), "-o", str(out),
                                   "--fps", "96", "--method", "screw-spline", "--precision", "double"])
    assert res.exit_code == 0, res.output
    stage = Usd.Stage.Open(str(out))
    door = UsdGeom.Xformable(stage.GetPrimAtPath("/World/Door"))
    times = np.arange(0, 48.0001, 0.25)
    errors = []
    for t in times:
        m = door.GetLocalTransformation(Usd.TimeCode(float(t)))
        p = m.Transform(Gf.Vec3d(-0.5, 0.5, 0.5))  # USD matrices act on row vectors; Transform applies them
        errors.append(max(abs(np.hypot(p[0] - 3.0, p[2]) - np.sqrt(2.5)), abs(p[1] - 0.5)))
    assert max(errors) <= 1e-9
