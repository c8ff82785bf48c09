"""The USD reader on splines, value blocks, mirrors and hostile op stacks (issue 9, issue 10 reader bullets).

OpenUSD, called here, is the oracle for every value; refusals are checked
for FILE, WHERE and exit 2 through the CLI.
"""
from __future__ import annotations

import os
import shutil
import subprocess
import sys
import warnings

import numpy as np
import pytest
from click.testing import CliRunner
from pxr import Usd, UsdGeom
from scipy.spatial.transform import Rotation

import keybake
from keybake.cli.main import cli
from keybake.errors import KeybakeError, KeybakeWarning

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
FID = os.path.join(ROOT, "fixtures", "usd", "fidelity")


def fid(name):
    return os.path.join(FID, name)


def load_recording(path):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        anim = keybake.load(path)
    return anim, [w.message for w in caught if isinstance(w.message, KeybakeWarning)]


def usd_matrix(path, prim, t):
    stage = Usd.Stage.Open(path)  # kept alive while the prim is used
    xf = UsdGeom.Xformable(stage.GetPrimAtPath(prim))
    return np.array(xf.GetLocalTransformation(Usd.TimeCode(t))).T


def test_spline_op_gives_a_track_with_its_knot_times():
    anim, caught = load_recording(fid("spline.usda"))
    (track,) = anim.tracks
    # knots at 0, 24, 40 (the fixture's text) and translate samples at 0, 48
    assert track.times.tolist() == [0.0, 24.0, 40.0, 48.0]
    assert "spline" in track.source and "3 knots" in track.source
    assert not caught
    for i, t in enumerate(track.times):
        m = usd_matrix(fid("spline.usda"), "/World/Arm", t)
        assert np.allclose(keybake.matrix_from_trs(track.translation[i], track.rotation[i], track.scale[i]), m,
                           atol=1e-12)


def test_inspect_shows_the_spline_and_its_knot_count():
    result = CliRunner().invoke(cli, ["inspect", fid("spline.usda")])
    assert result.exit_code == 0, result.output
    assert "spline" in result.output and "3 knots" in result.output and "tracks 1" in result.output


def test_value_block_reads_as_usd_plays_it():
    anim, caught = load_recording(fid("block.usda"))
    (track,) = anim.tracks
    assert track.euler is None  # the blocked op has no angle at t=100
    assert 100.0 in track.times.tolist()
    for i, t in enumerate(track.times):
        m = usd_matrix(fid("block.usda"), "/muda", t)
        assert np.allclose(keybake.matrix_from_trs(track.translation[i], track.rotation[i], track.scale[i]), m,
                           atol=1e-6)


def _ry_times_scale(deg, scale):
    """Column-vector Ry(deg)·diag(scale) (scipy)."""
    return Rotation.from_euler("y", deg, degrees=True).as_matrix() * np.asarray(scale)[None, :]


def test_mirror_before_the_rotate_op_keeps_angles_that_compose_as_trs():
    """testHWFaceCulling: T·S·R with S = (-1, 1, 1); the angles kept must compose as T·R·S between keys too."""
    path = fid("mirror.usda")
    anim, _ = load_recording(path)
    track = anim.tracks[0]
    assert track.euler_order == "Y"
    for i, t in enumerate(track.times):
        assert np.allclose(_ry_times_scale(track.euler[i, 1], track.scale[i]), usd_matrix(path, "/World/Mirror", t)[:3, :3],
                           atol=1e-6)
    # between the two mirrored keys (2, 3) the lerped angle must be what USD plays
    i = track.times.tolist().index(2.0)
    for u in (0.25, 0.5, 0.75):
        angle = (1 - u) * track.euler[i, 1] + u * track.euler[i + 1, 1]
        want = usd_matrix(path, "/World/Mirror", 2.0 + u)[:3, :3]
        assert np.allclose(_ry_times_scale(angle, track.scale[i]), want, atol=1e-5)


def test_non_uniform_scale_before_the_rotate_op_does_not_keep_angles(tmp_path):
    path = tmp_path / "squash.usda"
    path.write_text(open(fid("mirror.usda")).read().replace("(-1, 1, 1)", "(-2, 1, 1)"))
    anim, _ = load_recording(str(path))
    assert anim.tracks[0].euler is None


def test_single_rotate_op_after_translate_keeps_authored_angles():
    anim, _ = load_recording(fid("spin3.usda"))
    track = anim.tracks[0]
    assert track.euler_order == "Z" and track.euler[:, 2].tolist() == [0.0, 1440.0]


@pytest.mark.parametrize("name, op", [
    ("wrong_float2_translate.usda", "xformOp:translate"),
    ("wrong_string_rotateX.usda", "xformOp:rotateX"),
    ("wrong_int3_scale.usda", "xformOp:scale"),
    ("wrong_float_rotateXYZ.usda", "xformOp:rotateXYZ"),
    ("wrong_bogus_op.usda", "xformOp:bogus"),
    ("wrong_float4_orient.usda", "xformOp:orient"),
])
def test_wrong_op_types_are_refused_with_file_and_where(name, op):
    with pytest.raises(KeybakeError) as e:
        keybake.load(fid(name))
    assert e.value.file == fid(name)
    assert e.value.location() == f"/P {op}"
    result = CliRunner().invoke(cli, ["inspect", fid(name)])
    assert result.exit_code == 2
    assert "internal error" not in result.output and f"/P {op}" in result.output


def test_nan_orient_is_refused_like_a_nan_translate(tmp_path):
    with pytest.raises(KeybakeError) as e:
        keybake.load(fid("nan_orient.usda"))
    assert (e.value.file, e.value.track, e.value.time) == (fid("nan_orient.usda"), "/P", 10.0)
    assert "NaN" in e.value.what
    path = tmp_path / "nan_translate.usda"
    path.write_text(open(fid("nan_orient.usda")).read().replace("quatf xformOp:orient", "double3 xformOp:translate")
                    .replace("(1, 0, 0, 0)", "(1, 0, 0)").replace("(nan, 0, 0, 0)", "(nan, 0, 0)")
                    .replace('"xformOp:orient"', '"xformOp:translate"'))
    with pytest.raises(KeybakeError) as e2:
        keybake.load(str(path))
    assert (e2.value.track, e2.value.time) == ("/P", 10.0) and "NaN" in e2.value.what


def test_projective_matrix_is_refused():
    m = usd_matrix(fid("projective.usda"), "/P", 10)
    assert not np.allclose(m[3], [0, 0, 0, 1])  # the premise, by OpenUSD
    with pytest.raises(KeybakeError) as e:
        keybake.load(fid("projective.usda"))
    assert (e.value.track, e.value.time) == ("/P", 10.0)
    assert "projective" in e.value.what


def test_missing_op_surfaces_usd_diagnostic_once():
    anim, caught = load_recording(fid("missing_op.usda"))
    texts = [w.what for w in caught]
    assert len(texts) == 1 and "xformOp:rotateX" in texts[0] and texts[0].startswith("OpenUSD:")
    assert caught[0].file == fid("missing_op.usda")
    assert anim.tracks[0].times.tolist() == [0.0, 10.0]


def test_cli_prints_usd_diagnostic_once_with_the_typed_path(tmp_path):
    shutil.copy(fid("missing_op.usda"), tmp_path / "m.usda")
    out = subprocess.run([sys.executable, "-m", "keybake.cli.main", "resample", "m.usda", "-o", "out.json"],
                         cwd=tmp_path, capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    lines = [ln for ln in out.stderr.splitlines() if "xformOp:rotateX" in ln]
    assert len(lines) == 1 and lines[0].startswith("keybake: warning: m.usda: OpenUSD:")


def test_animated_children_of_instances_are_warned():
    anim, caught = load_recording(fid("instanced.usda"))
    assert [t.name for t in anim.tracks] == ["/Proto/Spinner"]
    (w,) = [w for w in caught if "instance" in w.what]
    assert w.location() == "/Instance" and "/Instance/Spinner" in w.what


def _big_usdc(tmp_path):
    """A .usdc of 20,000 translate samples: large enough that its values are read after the stage opens."""
    src = tmp_path / "big.usdc"
    stage = Usd.Stage.CreateNew(str(src))
    op = UsdGeom.Xform.Define(stage, "/A").AddTranslateOp()
    for i in range(20000):
        op.Set((float(i), 0.0, 0.0), float(i))
    stage.Save()
    return src


def test_usdc_truncated_while_read_is_an_error_not_sigbus(tmp_path):
    """OpenUSD memory-maps .usdc; USDC_USE_PREAD turns a truncation into an error."""
    src = _big_usdc(tmp_path)
    script = f"""
import os, keybake.formats.usd.read as u
from pxr import Usd
stage = Usd.Stage.Open({str(src)!r})
attr = stage.GetPrimAtPath('/A').GetAttribute('xformOp:translate')
os.truncate({str(src)!r}, 1000)
try:
    attr.Get(15000.0)
except Exception as exc:
    print('error', type(exc).__name__)
print('USDC_USE_PREAD', os.environ.get('USDC_USE_PREAD'))
"""
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                         env={k: v for k, v in os.environ.items() if k != "USDC_USE_PREAD"})
    assert out.returncode == 0, (out.returncode, out.stderr[-500:])
    assert "USDC_USE_PREAD 1" in out.stdout


def test_composition_warning_printed_once_per_bake(tmp_path):
    (tmp_path / "ref.usda").write_text(open(fid("spin3.usda")).read().replace(
        'def Xform "Top"\n', 'def Xform "Top" (\n    references = @./nothere.usda@\n)\n'))
    out = subprocess.run([sys.executable, "-m", "keybake.cli.main", "resample", "ref.usda", "-o", "out.usda",
                          "--method", "euler"], cwd=tmp_path, capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    lines = [ln for ln in out.stderr.splitlines() if "nothere.usda" in ln]
    assert len(lines) == 1 and lines[0].startswith("keybake: warning: ref.usda: OpenUSD"), out.stderr
    # a second read in one process reports it again
    for _ in range(2):
        _, caught = load_recording(str(tmp_path / "ref.usda"))
        assert len([w for w in caught if "nothere.usda" in w.what]) == 1


def test_usdc_truncated_during_the_read_is_a_keybake_error(tmp_path, monkeypatch):
    """The stage is opened, then the file shrinks before its values are read (pread: an error, no SIGBUS)."""
    import keybake.formats.usd.read as reader

    src = _big_usdc(tmp_path)
    opened = reader.open_stage

    def open_then_truncate(path, file):
        stage = opened(path, file)
        os.truncate(path, 1000)
        return stage

    monkeypatch.setattr(reader, "open_stage", open_then_truncate)
    with pytest.raises(KeybakeError) as e:
        keybake.load(str(src))
    assert e.value.file == str(src) and "truncated" in e.value.what
