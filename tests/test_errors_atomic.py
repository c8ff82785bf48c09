"""Atomic outputs (SPEC §8, issue 4): complete or untouched, never partial.

A writer that fails half-way (exception, disk full, Ctrl-C, SIGTERM) must
leave a pre-existing output byte-for-byte unchanged and no temporary file.
The failures are injected by monkeypatching the JSON format's writer — in
process, or in a child Python that patches it before calling the CLI (for
signals) — so production code carries no test hooks.
"""
from __future__ import annotations

import dataclasses
import errno
import json
import os
import signal
import subprocess
import sys
import textwrap
import time

import pytest

import keybake
from keybake.formats import FORMATS, atomic_output
from keybake.formats import json_format  # noqa: F401  (registers "json" in FORMATS)

try:
    from errorcases import (PRECIOUS, assert_one_error, assert_untouched, doc_bytes, good, keybake_command, run_cli,
                            snapshot, temp_leftovers)
except ImportError:  # pragma: no cover
    from .errorcases import (PRECIOUS, assert_one_error, assert_untouched, doc_bytes, good, keybake_command, run_cli,
                             snapshot, temp_leftovers)


def _half_writer(exc):
    """A JSON writer that writes half its bytes, then raises ``exc``."""
    real = FORMATS["json"]

    def write(animation, tmp_path, **kw):
        data = real.dumps(animation)
        with open(tmp_path, "wb") as f:
            f.write(data[: len(data) // 2])
        raise exc

    return dataclasses.replace(real, write=write)


@pytest.fixture
def job(tmp_path):
    (tmp_path / "in.json").write_bytes(doc_bytes(good()))
    return tmp_path, snapshot(tmp_path)


@pytest.mark.parametrize("exc, pieces, code", [
    (OSError(errno.ENOSPC, "No space left on device"), ["out.json: cannot write: No space left on device (disk full)"], 2),
    (PermissionError(errno.EACCES, "Permission denied"), ["out.json: cannot write: Permission denied"], 2),
    (RuntimeError("writer exploded"), ["internal error: RuntimeError: writer exploded", "--debug"], 2),
    (KeyboardInterrupt(), ["keybake: error: interrupted"], 130),
    (MemoryError(), ["out of memory"], 2),
], ids=["disk-full", "eacces", "bug", "ctrl-c", "memory"])
def test_failure_mid_write_leaves_output_untouched(job, monkeypatch, exc, pieces, code):
    folder, out = job
    monkeypatch.setitem(FORMATS, "json", _half_writer(exc))
    result = run_cli(["resample", "in.json", "-o", "out.json"], cwd=str(folder))
    line = assert_one_error(result, *pieces, code=code, internal_ok=isinstance(exc, RuntimeError)) if code == 2 else None
    if code != 2:
        assert "Traceback" not in result.stderr and result.code == code
        assert result.stderr.splitlines() == ["keybake: error: interrupted"]
    assert_untouched(out)
    assert line is None or line.startswith("keybake: error: ")


def test_failure_without_a_previous_output_leaves_nothing(job, monkeypatch):
    folder, _ = job
    monkeypatch.setitem(FORMATS, "json", _half_writer(OSError(errno.ENOSPC, "No space left on device")))
    result = run_cli(["resample", "in.json", "-o", "new.json"], cwd=str(folder))
    assert result.code == 2
    assert not (folder / "new.json").exists() and temp_leftovers(folder) == []


def test_library_save_failure_is_atomic(job, monkeypatch):
    folder, out = job
    anim = keybake.load(str(folder / "in.json"))
    monkeypatch.setitem(FORMATS, "json", _half_writer(KeyboardInterrupt()))
    with pytest.raises(KeyboardInterrupt):
        keybake.save(anim, out)
    assert_untouched(out)
    monkeypatch.setitem(FORMATS, "json", _half_writer(OSError(errno.EIO, "Input/output error")))
    with pytest.raises(keybake.KeybakeError) as e:
        keybake.save(anim, out)
    assert e.value.file == out and "Input/output error" in e.value.what
    assert_untouched(out)


def test_failure_in_rename_is_atomic(job, monkeypatch):
    folder, out = job

    def refuse(src, dst):
        raise OSError(errno.EXDEV, "Invalid cross-device link")

    monkeypatch.setattr(os, "replace", refuse)
    result = run_cli(["resample", "in.json", "-o", "out.json"], cwd=str(folder))
    assert_one_error(result, "out.json: cannot write: Invalid cross-device link")
    assert_untouched(out)


def test_success_replaces_keeps_mode_and_symlink(job):
    folder, out = job
    os.chmod(out, 0o640)
    os.symlink("out.json", folder / "link.json")
    result = run_cli(["resample", "in.json", "-o", "link.json"], cwd=str(folder))
    assert result.code == 0, result.stderr
    assert os.path.islink(folder / "link.json")  # the link is kept, its target replaced
    assert json.loads((folder / "out.json").read_bytes())["format"] == "keybake"
    assert os.stat(out).st_mode & 0o777 == 0o640
    assert temp_leftovers(folder) == []


def test_atomic_output_cleans_up_on_any_exception(tmp_path):
    dst = snapshot(tmp_path)
    with pytest.raises(ZeroDivisionError):
        with atomic_output(dst) as tmp:
            assert os.path.dirname(tmp) == str(tmp_path) and tmp.endswith(".json")
            with open(tmp, "wb") as f:
                f.write(b"partial")
            1 / 0
    assert_untouched(dst)


# -- signals, in a real process -------------------------------------------------

CHILD = textwrap.dedent("""
    import dataclasses, os, sys, time
    from keybake.formats import FORMATS, json_format
    real = FORMATS["json"]

    def write(animation, tmp_path, **kw):
        data = real.dumps(animation)
        with open(tmp_path, "wb") as f:
            f.write(data[: len(data) // 2])
            f.flush()
        open(sys.argv[1], "w").close()  # tell the parent we are mid-write
        time.sleep(60)
        raise AssertionError("not interrupted")

    FORMATS["json"] = dataclasses.replace(real, write=write)
    from keybake.cli.main import main
    main(["resample", "in.json", "-o", "out.json"])
""")


@pytest.mark.parametrize("sig, code", [(signal.SIGTERM, 128 + signal.SIGTERM), (signal.SIGINT, 130)],
                         ids=["sigterm", "sigint"])
def test_signal_mid_write_leaves_output_untouched(job, sig, code):
    folder, out = job
    ready = folder / "ready"
    proc = subprocess.Popen([sys.executable, "-c", CHILD, str(ready)], cwd=str(folder),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    try:
        deadline = time.monotonic() + 30
        while not ready.exists():
            assert proc.poll() is None, proc.communicate()
            assert time.monotonic() < deadline, "child never reached the write"
            time.sleep(0.01)
        assert temp_leftovers(folder), "the half-written temporary file should exist now"
        proc.send_signal(sig)
        _, err = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
    err = err.decode()
    assert proc.returncode == code, err
    assert "Traceback" not in err
    if sig == signal.SIGINT:
        assert err.splitlines() == ["keybake: error: interrupted"]
    assert_untouched(out)


def test_closed_stdout_is_quiet(tmp_path):
    """``keybake resample big.json -o - | head -1``: no traceback, exit 141."""
    doc = good()
    doc["tracks"][0].update(times=[0, 240000], translation=[[0, 0, 0], [1, 2, 3]],
                            rotation=[[1, 0, 0, 0], [0, 0, 1, 0]], scale=[[1, 1, 1]])
    doc["endTimeCode"] = 240000
    (tmp_path / "in.json").write_bytes(doc_bytes(doc))
    proc = subprocess.Popen(keybake_command() + ["resample", "in.json", "-o", "-"], cwd=str(tmp_path),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    proc.stdout.readline()
    proc.stdout.close()  # the reader goes away, like head -1
    err = proc.stderr.read().decode()
    proc.wait(timeout=60)
    assert err == "", err
    assert proc.returncode == 141


@pytest.mark.parametrize("redirect, args, code, pieces", [
    (">&-", ["resample", "in.json", "-o", "-"], 2, "keybake: error: -: standard output is closed"),
    ("<&-", ["resample", "-", "-o", "out.json"], 2, "keybake: error: -: standard input is closed"),
    (">&-", ["resample", "in.json", "-o", "new.json"], 0, None),
], ids=["stdout-closed", "stdin-closed", "stdout-closed-unused"])
def test_closed_standard_streams(tmp_path, redirect, args, code, pieces):
    (tmp_path / "in.json").write_bytes(doc_bytes(good()))
    out = snapshot(tmp_path)
    cmd = ["sh", "-c", f'exec "$0" "$@" {redirect}', *keybake_command(), *args]
    stdout = {} if redirect == ">&-" else {"stdout": subprocess.PIPE}  # the shell closes the other one
    proc = subprocess.run(cmd, cwd=str(tmp_path), stderr=subprocess.PIPE, timeout=60, **stdout)
    err = proc.stderr.decode()
    assert proc.returncode == code, err
    assert "Traceback" not in err
    if pieces:
        assert len(err.splitlines()) == 1 and err.startswith(pieces), err
    else:
        assert err == "" and (tmp_path / "new.json").exists()
    assert_untouched(out)
