"""The spline methods through the public API: the CLI bake of issue 11 against
scipy, derivative plumbing in ``keybake.evaluate``, and their declarations."""
from __future__ import annotations

import json

import numpy as np
import pytest
from click.testing import CliRunner
from scipy.interpolate import CubicSpline
from scipy.spatial.transform import Rotation, RotationSpline

import keybake
from helpers import doc_from_arrays, make_track
from keybake.cli.main import cli
from keybake.methods import METHODS


def test_cli_resample_cubic_at_60_fps_equals_scipy(tmp_path):
    rng = np.random.default_rng(6)
    times = np.array([0.0, 5.0, 6.5, 14.0, 20.0])
    rot = Rotation.from_rotvec(rng.normal(size=(5, 3))).as_quat(scalar_first=True)
    rot[::2] *= -1
    trans = rng.normal(size=(5, 3)) * 5
    doc = doc_from_arrays(dict(times=times, rotation=rot, translation=trans), tcps=24, fps=24)
    src = tmp_path / "keys.json"
    src.write_text(json.dumps(doc))
    out = tmp_path / "out.json"
    res = CliRunner().invoke(cli, ["resample", str(src), "-o", str(out), "--fps", "60", "--method", "cubic"])
    assert res.exit_code == 0, res.output
    baked = json.loads(out.read_text())["tracks"][0]
    t = np.asarray(baked["times"])
    np.testing.assert_allclose(t, np.arange(0, 20.0001, 0.4), atol=1e-12)
    ref = RotationSpline(times, Rotation.from_quat(rot, scalar_first=True))(t)
    angle = (Rotation.from_quat(baked["rotation"], scalar_first=True) * ref.inv()).magnitude()
    assert angle.max() <= 1e-9
    np.testing.assert_allclose(baked["translation"], CubicSpline(times, trans, bc_type="not-a-knot")(t), atol=1e-9)


def _track():
    return make_track(dict(times=np.array([0.0, 2.0, 5.0, 6.0]),
                           rotation=Rotation.from_rotvec([[0, 0, 0], [0, 1, 0], [1, 1, 0], [1, 2, 1]]).as_quat(scalar_first=True),
                           translation=np.array([[0.0, 0, 0], [1, 0, 0], [1, 3, 0], [0, 0, 2]])))


@pytest.mark.parametrize("method", ["cubic", "squad", "screw-spline"])
def test_derivatives_are_zero_where_held_and_reversed_on_pingpongs_way_back(method):
    tr = _track()
    inside = np.array([0.5, 1.7, 3.3, 5.5])
    lin, ang = keybake.evaluate([tr], inside, method=method, derivative=1)
    assert np.abs(ang).max() > 0.01 and np.abs(lin).max() > 0.01
    held = keybake.evaluate([tr], np.array([-3.0, 7.0]), method=method, derivative=1)
    assert not held[0].any() and not held[1].any()
    # pingpong: t = 12 − x (x inside) plays x backwards
    back = keybake.evaluate([tr], 12.0 - inside, method=method, extrapolate="pingpong", derivative=1)
    np.testing.assert_allclose(back[1], -ang, atol=1e-12)
    np.testing.assert_allclose(back[0], -lin, atol=1e-12)
    acc = keybake.evaluate([tr], inside, method=method, derivative=2)
    back2 = keybake.evaluate([tr], 12.0 - inside, method=method, extrapolate="pingpong", derivative=2)
    np.testing.assert_allclose(back2[1], acc[1], atol=1e-9)


def test_derivative_of_a_method_without_one_is_refused_naming_the_parameter():
    with pytest.raises(keybake.KeybakeError) as e:
        keybake.evaluate([_track()], np.array([1.0]), method="slerp", derivative=1)
    assert e.value.param == "method"
    with pytest.raises(keybake.KeybakeError) as e:
        keybake.evaluate([_track()], np.array([1.0]), method="cubic", derivative=3)
    assert e.value.param == "derivative"


def test_declared_continuity_of_the_spline_methods():
    assert {n: METHODS[n].continuity for n in ("cubic", "squad", "screw-spline")} == \
        {"cubic": 2, "squad": 1, "screw-spline": 2}
    assert all(METHODS[n].trusted and not METHODS[n].needs_euler for n in ("cubic", "squad", "screw-spline"))


def test_resample_with_the_spline_methods_bakes_unit_sign_continuous_quaternions():
    anim = keybake.Animation(tracks=[_track()], time_codes_per_second=24.0, frames_per_second=24.0)
    for method in ("cubic", "squad", "screw-spline"):
        baked = keybake.resample(anim, fps=96, method=method)
        q = baked.tracks[0].rotation
        np.testing.assert_allclose(np.linalg.norm(q, axis=1), 1.0, atol=1e-12)
        assert np.all(np.sum(q[1:] * q[:-1], axis=1) > 0)
