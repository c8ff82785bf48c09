"""Issue 10: no input overwritten unless --force, nothing dropped silently,
bounded reads, and a FILE and WHERE in every refusal.

Each test runs the real command line (in-process, or as a subprocess where
signals and exit codes matter) and checks the behaviour the issue asks for;
a refused run leaves every file in the folder byte-identical with no
temporary file (:func:`folder_state`).
"""
from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time

import orjson
import pytest

import keybake
from keybake.errors import KeybakeError

try:
    from errorcases import assert_one_error, doc_bytes, folder_state, good, keybake_command, run_cli, temp_leftovers
except ImportError:  # pragma: no cover
    from .errorcases import (assert_one_error, doc_bytes, folder_state, good, keybake_command, run_cli,
                             temp_leftovers)

HERE = os.path.dirname(os.path.abspath(__file__))
TRS = os.path.join(HERE, "..", "fixtures", "usd", "trs.usda")


def refused_untouched(tmp_path, args, *pieces):
    """Run, expect one error line with ``pieces``, and every file of the folder unchanged."""
    before = folder_state(tmp_path)
    result = run_cli(args, cwd=str(tmp_path))
    line = assert_one_error(result, *pieces)
    assert folder_state(tmp_path) == before
    assert temp_leftovers(tmp_path) == []
    return line


# -- 1. no input is ever overwritten unless asked -------------------------------------

@pytest.mark.parametrize("command", ["resample", "convert"])
@pytest.mark.parametrize("spelling", ["in.json", "./in.json", "link.json", "sub/../in.json"])
def test_json_output_naming_the_input_is_refused_before_reading(tmp_path, command, spelling):
    (tmp_path / "in.json").write_bytes(doc_bytes(good()))
    (tmp_path / "sub").mkdir()
    os.symlink("in.json", tmp_path / "link.json")
    refused_untouched(tmp_path, [command, "in.json", "-o", spelling],
                      f"keybake: error: {spelling}: --force: writing would replace the input in.json",
                      "expected another output path")


@pytest.mark.parametrize("command", ["resample", "convert"])
def test_force_replaces_the_input(tmp_path, command):
    src = tmp_path / "in.json"
    src.write_bytes(doc_bytes(good()))
    result = run_cli([command, "in.json", "-o", "in.json", "--force"], cwd=str(tmp_path))
    assert result.code == 0, result.stderr
    assert orjson.loads(src.read_bytes())["tracks"][0]["name"] == "/World/Arm"  # a keybake bake now
    assert src.read_bytes() != doc_bytes(good())


def test_out_dir_equal_to_the_inputs_folder_is_refused(tmp_path):
    for name in ("a.json", "b.json"):
        (tmp_path / name).write_bytes(doc_bytes(good()))
    refused_untouched(tmp_path, ["resample", "a.json", "b.json", "--out-dir", "."],
                      "--force: writing would replace the input a.json")


def test_batch_output_that_is_another_input_is_refused(tmp_path):
    (tmp_path / "d").mkdir()
    (tmp_path / "a.json").write_bytes(doc_bytes(good()))
    (tmp_path / "d" / "a2.json").write_bytes(doc_bytes(good()))
    os.symlink("a2.json", tmp_path / "d" / "a.json")  # d/a.json, the output of a.json, is the input d/a2.json
    before = folder_state(tmp_path / "d")
    result = run_cli(["resample", "a.json", "d/a2.json", "--out-dir", "d"], cwd=str(tmp_path))
    assert_one_error(result, "d/a.json: --force: writing would replace the input d/a2.json")
    assert folder_state(tmp_path / "d") == before


def test_usd_flatten_over_the_input_needs_force(tmp_path):
    from pxr import Usd

    shutil.copy(TRS, tmp_path / "shot.usda")
    refused_untouched(tmp_path, ["resample", "shot.usda", "-o", "./shot.usda", "--usd-layout", "flatten"],
                      "./shot.usda: --force: writing would replace the input shot.usda")
    ok = run_cli(["resample", "shot.usda", "-o", "shot.usda", "--usd-layout", "flatten", "--force"], cwd=str(tmp_path))
    assert ok.code == 0, ok.stderr
    assert Usd.Stage.Open(str(tmp_path / "shot.usda")).GetPrimAtPath("/World/Ground").IsValid()


@pytest.mark.parametrize("layout, why", [("overlay", "an overlay would sublayer itself"),
                                         ("delta", "a delta holds only the baked overs")])
@pytest.mark.parametrize("force", [[], ["--force"]])
def test_overlay_and_delta_over_their_own_input_are_refused_even_with_force(tmp_path, layout, why, force):
    shutil.copy(TRS, tmp_path / "shot.usda")
    os.symlink("shot.usda", tmp_path / "link.usda")
    for out in ("shot.usda", "link.usda"):
        refused_untouched(tmp_path, ["resample", "shot.usda", "-o", out, "--usd-layout", layout, *force],
                          f"{out}: --usd-layout: the output is the input: {why}", "--usd-layout flatten --force")


def test_library_save_refuses_the_source_unless_forced(tmp_path):
    src = tmp_path / "in.json"
    src.write_bytes(doc_bytes(good()))
    anim = keybake.load(str(src))
    with pytest.raises(KeybakeError) as e:
        keybake.save(keybake.resample(anim, fps=48), str(src))
    assert e.value.param == "force" and e.value.file == str(src)
    assert src.read_bytes() == doc_bytes(good())
    keybake.save(keybake.resample(anim, fps=48), str(src), force=True)
    assert len(keybake.load(str(src)).tracks[0].times) == 49


# -- 2. nothing dropped silently -----------------------------------------------------

def _dup_tracks() -> bytes:
    return b'{"format": "keybake", "version": 1, "tracks": [' + json.dumps(good()["tracks"][0]).encode() + b'], "tracks": []}'


def _dup_in_track() -> bytes:
    track = json.dumps(good()["tracks"][0])
    return (b'{"format": "keybake", "version": 1, "tracks": [' + track[:-1].encode()
            + b', "scale"  :  [[2, 2, 2]]}]}')


@pytest.mark.parametrize("data, pointer, key", [
    (_dup_tracks(), "/tracks", "tracks"),
    (_dup_in_track(), "/tracks/0/scale", "scale"),
    (b'{"format": "keybake", "version": 1, "version": 1, "tracks": []}', "/version", "version"),
])
def test_duplicate_json_keys_are_an_error_with_the_pointer(tmp_path, data, pointer, key):
    (tmp_path / "in.json").write_bytes(data)
    (tmp_path / "out.json").write_bytes(b"precious")
    refused_untouched(tmp_path, ["resample", "in.json", "-o", "out.json"],
                      f"keybake: error: in.json: {pointer}: expected each key once in an object, got {key!r} more than once")


def test_a_key_spelt_inside_a_string_is_not_a_duplicate(tmp_path):
    doc = good()
    doc["tracks"][0]["name"] = '/World/A"rm": "x'  # text that looks like a key end
    (tmp_path / "in.json").write_bytes(doc_bytes(doc))
    assert keybake.load(str(tmp_path / "in.json")).tracks[0].name == doc["tracks"][0]["name"]


def test_times_outside_the_range_are_named_in_a_warning(tmp_path):
    (tmp_path / "in.json").write_bytes(doc_bytes(good()))
    result = run_cli(["resample", "in.json", "-o", "-", "--times=-3,0,5,100"], cwd=str(tmp_path))
    assert result.code == 0, result.stderr
    assert result.stderr.splitlines() == [
        "keybake: warning: in.json: --times: 2 sample time(s) outside [0, 24] dropped: -3, 100"]
    assert orjson.loads(result.stdout)["tracks"][0]["times"] == [0.0, 5.0]
    strict = run_cli(["resample", "in.json", "-o", "out.json", "--times=-3,0,5,100", "--strict"], cwd=str(tmp_path))
    assert_one_error(strict, "--times: 2 sample time(s) outside [0, 24] dropped: -3, 100")
    assert not (tmp_path / "out.json").exists()


# -- 3. diff gates that can fail, strict JSON ------------------------------------------

@pytest.mark.parametrize("flag", ["--pos-tol", "--rot-tol", "--scale-tol", "--dist-tol"])
@pytest.mark.parametrize("value", ["nan", "-1", "inf"])
def test_diff_tolerances_must_be_finite_and_not_negative(tmp_path, flag, value):
    (tmp_path / "a.json").write_bytes(doc_bytes(good()))
    result = run_cli(["diff", "a.json", "a.json", f"{flag}={value}"], cwd=str(tmp_path))
    assert_one_error(result, f"keybake: error: {flag}: expected a finite number >= 0")


def test_diff_json_is_strict_json(tmp_path):
    (tmp_path / "a.json").write_bytes(doc_bytes(good()))
    (tmp_path / "b.json").write_bytes(doc_bytes(dict(good(), tracks=[])))
    result = run_cli(["diff", "a.json", "b.json", "--json"], cwd=str(tmp_path))
    assert result.code == 1, result.stderr

    def refuse(token):
        raise ValueError(f"non-standard JSON token {token}")

    doc = json.loads(result.stdout, parse_constant=refuse)  # Infinity / NaN would raise
    assert doc["tracks"][0]["missing"] and doc["tracks"][0]["pos"] is None


# -- 4. bounded reads -------------------------------------------------------------

def test_a_character_device_named_json_is_not_read(tmp_path):
    os.symlink("/dev/zero", tmp_path / "zero.json")
    t0 = time.perf_counter()
    result = run_cli(["inspect", "zero.json"], cwd=str(tmp_path))
    assert_one_error(result, "keybake: error: zero.json: expected a regular file or a pipe, got a character device")
    assert time.perf_counter() - t0 < 10


def test_stdin_is_read_up_to_the_cap(monkeypatch):
    import keybake.formats.bounded as bounded

    monkeypatch.setattr(bounded, "MAX_READ_BYTES", 100)
    result = run_cli(["inspect", "-"], input=doc_bytes(good()))
    assert_one_error(result, "keybake: error: -: expected at most 100 B (keybake's read limit), got more")
    small = doc_bytes({"format": "keybake", "version": 1, "tracks": []})
    assert len(small) < 100 and run_cli(["inspect", "-"], input=small).code == 0


def test_a_large_regular_file_is_refused_before_reading(tmp_path, monkeypatch):
    import keybake.formats.bounded as bounded

    monkeypatch.setattr(bounded, "MAX_READ_BYTES", 100)
    (tmp_path / "in.json").write_bytes(doc_bytes(good()))
    result = run_cli(["inspect", "in.json"], cwd=str(tmp_path))
    assert_one_error(result, "in.json: expected at most 100 B (keybake's read limit), got ")


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="needs FIFOs")
def test_a_fifo_is_read_and_sigterm_during_a_read_exits_promptly(tmp_path):
    fifo = tmp_path / "pipe.json"
    os.mkfifo(fifo)
    proc = subprocess.Popen(keybake_command() + ["inspect", str(fifo)], stderr=subprocess.PIPE, stdout=subprocess.PIPE)
    with open(fifo, "wb") as writer:  # opened: keybake is now blocked reading, with more to come
        writer.write(b'{"format": "keybake", ')
        writer.flush()
        time.sleep(1.0)
        proc.send_signal(signal.SIGTERM)
        t0 = time.perf_counter()
        _, err = proc.communicate(timeout=20)
    assert time.perf_counter() - t0 < 10
    assert proc.returncode == 143, err
    assert err.decode().splitlines() == ["keybake: error: terminated (SIGTERM)"]
    # and a FIFO that ends is read like a file
    proc = subprocess.Popen(keybake_command() + ["inspect", str(fifo), "--json"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE)
    with open(fifo, "wb") as writer:
        writer.write(doc_bytes(good()))
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 0, err
    assert json.loads(out)["tracks"][0]["name"] == "/World/Arm"


def test_memory_guard_uses_the_output_formats_bytes_per_sample(tmp_path):
    from keybake.formats import BYTES_PER_SAMPLE

    (tmp_path / "in.json").write_bytes(doc_bytes(good()))
    # 2,400,001 samples: 1100 B each for .usdc (2.46 GiB) is over 2G; 128 B each for JSON (0.29 GiB) is not
    args = ["resample", "in.json", "--fps", "2400000", "--max-memory", "2G"]
    (tmp_path / "out.usdc").write_bytes(b"precious")
    line = refused_untouched(tmp_path, args + ["-o", "out.usdc"], "keybake: error: --max-memory: 2400001 samples")
    assert f"({BYTES_PER_SAMPLE['.usdc']:g} B per sample for this output, measured)" in line
    assert "exceed the limit of 2 GiB" in line
    assert BYTES_PER_SAMPLE[".usdc"] > 5 * BYTES_PER_SAMPLE[".json"]  # measured: 808 vs 101 B


def test_library_memory_guard_refuses_before_allocating():
    anim = keybake.formats.json_format.loads_json(doc_bytes(good()))
    t0 = time.perf_counter()
    with pytest.raises(KeybakeError) as e:
        keybake.resample(anim, fps=24e6, max_memory=2 ** 30, bytes_per_sample=1100)
    assert e.value.param == "max_memory" and "24000001 samples" in e.value.what
    assert time.perf_counter() - t0 < 5


# -- 5. every refusal has FILE and WHERE ---------------------------------------------

def test_usd_time_codes_per_second_zero_names_the_field(tmp_path):
    (tmp_path / "tc.usda").write_text('#usda 1.0\n(\n    timeCodesPerSecond = 0\n)\ndef Xform "A"\n{\n'
                                      '    double3 xformOp:translate.timeSamples = { 0: (0,0,0), 10: (1,0,0) }\n'
                                      '    uniform token[] xformOpOrder = ["xformOp:translate"]\n}\n')
    refused_untouched(tmp_path, ["resample", "tc.usda", "-o", "out.usda"],
                      "keybake: error: tc.usda: timeCodesPerSecond: expected a positive number, got 0")


def test_usdc_on_stdin(tmp_path):
    # flattened: an overlay's relative sublayer path would not resolve from stdin's temporary folder
    assert run_cli(["convert", TRS, "-o", str(tmp_path / "trs.usdc"), "--usd-layout", "flatten"]).code == 0
    data = (tmp_path / "trs.usdc").read_bytes()
    assert data.startswith(b"PXR-USDC")
    ok = run_cli(["inspect", "-", "--input-format", "usd", "--json"], input=data)
    assert ok.code == 0, ok.stderr
    assert json.loads(ok.stdout)["tracks"]
    as_json = run_cli(["inspect", "-"], input=data)
    assert_one_error(as_json, "keybake: error: -: --input-format: expected keybake JSON, got binary USD (.usdc) data")


def test_a_file_named_dot_json_is_json(tmp_path):
    (tmp_path / ".json").write_bytes(doc_bytes(good()))
    result = run_cli(["resample", ".json", "-o", "out.json"], cwd=str(tmp_path))
    assert result.code == 0, result.stderr
    assert (tmp_path / "out.json").exists()


def test_a_legal_long_output_name_is_written(tmp_path):
    (tmp_path / "in.json").write_bytes(doc_bytes(good()))
    for name in ("o" * 250 + ".json", "é" * 125 + ".json"):  # 255 bytes, the most a name may have
        assert len(os.fsencode(name)) <= 255
        result = run_cli(["resample", "in.json", "-o", name], cwd=str(tmp_path))
        assert result.code == 0, result.stderr
        assert (tmp_path / name).exists() and temp_leftovers(tmp_path) == []


@pytest.mark.parametrize("encoding, what", [("utf-16", "got UTF-16"), ("utf-16-le", "got UTF-16"),
                                            ("utf-16-be", "got UTF-16"), ("utf-32", "got UTF-32"),
                                            ("utf-8-sig", "without a byte order mark")])
def test_not_utf8_json_says_so(tmp_path, encoding, what):
    (tmp_path / "in.json").write_bytes(json.dumps(good()).encode(encoding))
    refused_untouched(tmp_path, ["resample", "in.json", "-o", "out.json"],
                      "keybake: error: in.json: 1:1: expected UTF-8 JSON", what)


def test_mesh_with_two_vertices_is_measured_and_a_missing_mesh_is_keybakes_message(tmp_path):
    (tmp_path / "a.json").write_bytes(doc_bytes(good()))
    b = good()
    b["tracks"][0]["translation"][1] = [1, 0.5, 0]
    (tmp_path / "b.json").write_bytes(doc_bytes(b))
    (tmp_path / "two.obj").write_text("v 0 0 0\nv 1 0 0\n")
    result = run_cli(["diff", "a.json", "b.json", "--mesh", "two.obj", "--json"], cwd=str(tmp_path))
    assert result.code == 1, result.stderr
    track = json.loads(result.stdout)["tracks"][0]
    assert track["mesh"] == pytest.approx(0.5)  # both points move by the translation difference
    missing = run_cli(["diff", "a.json", "b.json", "--mesh", "nope.obj"], cwd=str(tmp_path))
    assert_one_error(missing, "keybake: error: nope.obj: no such file")
    (tmp_path / "empty.obj").write_text("")
    empty = run_cli(["diff", "a.json", "b.json", "--mesh", "empty.obj"], cwd=str(tmp_path))
    assert_one_error(empty, "keybake: error: empty.obj: expected a mesh with vertices, got none")


# -- the schema once per track shape (100k tracks in seconds, not minutes) ---------------

@pytest.mark.parametrize("bad, pointer, what", [
    (lambda t: t["times"].__setitem__(1, "12"), "/tracks/700/times/1", 'expected number, got "12"'),
    (lambda t: t.__setitem__("name", ""), "/tracks/700/name", "expected a non-empty string"),
    (lambda t: t.__setitem__("rotate", 1), "/tracks/700", "unexpected field(s): 'rotate'"),
    (lambda t: t["translation"].__setitem__(0, [0, 0]), "/tracks/700/translation/0", "expected at least 3 items, got 2"),
])
def test_a_bad_track_among_many_alike_is_found_where_it_is(bad, pointer, what):
    """Tracks of one shape are validated once; a track that differs (by any value the schema judges) is validated itself."""
    doc = good()
    doc["tracks"] = [dict(good()["tracks"][0], name=f"/World/T{i}") for i in range(1000)]
    bad(doc["tracks"][700])
    with pytest.raises(KeybakeError) as e:
        keybake.formats.json_format.loads_json(doc_bytes(doc), "many.json")
    assert e.value.pointer == pointer and what in e.value.what, (e.value.pointer, e.value.what)


def test_a_dropped_time_is_never_printed_as_the_bound_it_missed():
    """A key end of 9.99999976 (float32 seconds read back) and --times 10: `{:g}` printed "outside [0, 10] dropped: 10"."""
    import warnings

    from keybake.errors import KeybakeWarning

    track = keybake.model.Track(name="/A", times=[0.0, 9.99999976], translation=[[0, 0, 0], [1, 0, 0]])
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        keybake.resample(keybake.model.Animation(tracks=[track]), times=[0.0, 5.0, 10.0])
    (message,) = [str(w.message) for w in caught if issubclass(w.category, KeybakeWarning) and "dropped" in str(w.message)]
    assert "outside [0.0, 9.99999976] dropped: 10.0" in message
