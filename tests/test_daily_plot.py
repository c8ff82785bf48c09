"""keybake plot (issue 15 item 1): an image is produced; the plotted curves are the motion's."""
from __future__ import annotations

import os
import sys

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import keybake
from errorcases import run_cli

ARM = os.path.join(os.path.dirname(__file__), "..", "fixtures", "examples", "arm.json")


def test_arm_curves_match_the_fixtures_motion():
    """arm.json: x goes 0 -> 2 and the arm turns 180 deg about y in one second (24 time codes at 24/s)."""
    from keybake.plot import curves

    anim = keybake.load(ARM)
    c = curves(anim.tracks[0], anim, method="slerp")
    assert np.allclose(c["seconds"], c["t"] / 24.0)
    np.testing.assert_allclose(c["translate"][:, 0], 2.0 * c["seconds"], atol=1e-12)
    np.testing.assert_allclose(c["linear_speed"], 2.0, rtol=1e-9)
    np.testing.assert_allclose(c["angular_speed"], 180.0, rtol=1e-6)
    # Euler XYZ (USD: R = Rz Ry Rx) from scipy's extrinsic "xyz", independently of keybake's Euler code
    expected = Rotation.from_rotvec(np.outer(np.radians(180.0 * c["seconds"]), [0, 1, 0]))
    got = Rotation.from_euler("xyz", c["rotate"], degrees=True)
    assert np.degrees((got.inv() * expected).magnitude()).max() < 1e-6
    assert np.abs(np.diff(c["rotate"], axis=0)).max() < 5.0  # filtered: no jump through the gimbal lock at 90
    assert list(c["t"][c["keys"]]) == [0.0, 12.0, 24.0]


def test_plot_png_of_a_file_and_its_bake(tmp_path):
    matplotlib = pytest.importorskip("matplotlib")
    from matplotlib.image import imread

    baked = tmp_path / "screw.json"
    assert run_cli(["resample", ARM, "-o", baked, "--method", "screw"]).code == 0
    out = tmp_path / "sub" / "curves.png"
    result = run_cli(["plot", ARM, baked, "-o", out, "--parents"])
    assert result.code == 0, result.stderr
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    pixels = imread(str(out))
    assert pixels.shape[0] > 800 and pixels.shape[1] > 400  # 5 rows: 4 channels + the deviation
    assert pixels[..., :3].std() > 0.05  # not a blank page
    assert matplotlib.get_backend().lower() == "agg"


@pytest.mark.parametrize("ext", [".svg", ".pdf"])
def test_plot_other_formats_and_compare_method(tmp_path, ext):
    pytest.importorskip("matplotlib")
    out = tmp_path / ("m" + ext)
    result = run_cli(["plot", ARM, "-o", out, "--compare-method", "screw", "--channels", "rotate,speed"])
    assert result.code == 0, result.stderr
    head = out.read_bytes()[:200]
    assert (b"<svg" in head or b"<?xml" in head) if ext == ".svg" else head.startswith(b"%PDF")


def test_plot_refusals(tmp_path):
    bad_channel = run_cli(["plot", ARM, "-o", tmp_path / "x.png", "--channels", "rotate,colour"])
    assert bad_channel.code == 2 and "--channels: expected channels among translate, rotate" in bad_channel.stderr
    bad_ext = run_cli(["plot", ARM, "-o", tmp_path / "x.gif"])
    assert bad_ext.code == 2 and "expected an image extension (.png, .svg, .pdf), got '.gif'" in bad_ext.stderr
    both = run_cli(["plot", ARM, ARM, "-o", tmp_path / "x.png", "--compare-method", "screw"])
    assert both.code == 2 and "exclusive" in both.stderr


def test_missing_matplotlib_names_the_extra(tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "matplotlib", None)  # import matplotlib -> ImportError
    result = run_cli(["plot", ARM, "-o", tmp_path / "x.png"])
    assert result.code == 2
    assert result.stderr.strip() == ('keybake: error: plotting needs matplotlib; expected it installed: '
                                     'pip install "keybake[plot]"')


def test_plot_fps_and_method_choose_the_curve_samples():
    from keybake.plot import curves

    anim = keybake.load(ARM)
    c = curves(anim.tracks[0], anim, fps=7)  # 24 time codes at 24/s: 1 s at 7 samples/s, plus the key at 12
    np.testing.assert_allclose(c["t"], np.sort(np.append(np.arange(8) * 24 / 7, 12.0)), atol=1e-9)
    screw = curves(anim.tracks[0], anim, method="screw", fps=7)
    assert np.abs(screw["translate"][:, 2]).max() > 0.1  # the screw's arc leaves the line slerp keeps
    assert np.abs(c["translate"][:, 2]).max() == 0.0


def test_plot_report_names_inputs_and_the_image(tmp_path):
    pytest.importorskip("matplotlib")
    out = tmp_path / "c.png"
    result = run_cli(["plot", ARM, "-o", out, "--report", "-", "--channels", "translate"])
    assert result.code == 0, result.stderr
    import json

    report = json.loads(result.stdout)
    assert report["command"] == "plot" and report["inputs"] == [ARM] and report["outputs"] == [str(out)]
