"""``python -m pytest --update-golden`` reproduces the committed goldens byte for byte.

The regeneration is run into temporary folders (the same code path the flag
runs, tests/goldens.py), in this process and in a fresh process with another
hash seed, and compared with each other and with the committed files.  So
regenerating on a clean checkout leaves ``git status`` clean.
"""
from __future__ import annotations

import filecmp
import io
import os
import subprocess
import sys

import pytest

import goldens
import keybake

HERE = os.path.dirname(os.path.abspath(__file__))


def _relative_files(root: str) -> dict:
    out = {}
    for folder, _, files in os.walk(root):
        for name in files:
            path = os.path.join(folder, name)
            out[os.path.relpath(path, root)] = path
    return out


@pytest.fixture(scope="module")
def rebuilt(tmp_path_factory):
    """{family: folder} of one in-process regeneration."""
    base = tmp_path_factory.mktemp("goldens")
    roots = {family: str(base / family) for family in goldens.BUILDERS}
    goldens.regenerate(roots)
    return roots


def test_regeneration_writes_every_committed_golden_and_nothing_else(rebuilt):
    json_files = set(_relative_files(rebuilt["json"]))
    assert json_files == {os.path.join(c, "expected.json") for c in goldens.json_cases()}
    usd_files = set(_relative_files(rebuilt["usd"]))
    committed_usd = {n for n in os.listdir(goldens.USD_GOLDEN) if n.endswith(".usda")}
    assert usd_files == committed_usd == {f"{c}.usda" for c in goldens.usd_cases()}


def test_regeneration_in_another_process_and_hash_seed_gives_the_same_bytes(rebuilt, tmp_path):
    env = dict(os.environ, PYTHONHASHSEED="12345")
    proc = subprocess.run([sys.executable, os.path.join(HERE, "goldens.py"), str(tmp_path)], env=env,
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    for family, root in rebuilt.items():
        files = _relative_files(root)
        match, mismatch, errors = filecmp.cmpfiles(root, str(tmp_path / family), sorted(files), shallow=False)
        assert not mismatch and not errors and len(match) == len(files), (family, mismatch, errors)


def test_regeneration_reproduces_the_committed_bytes(rebuilt):
    """What ``--update-golden`` would write equals what is committed (so it leaves no diff)."""
    differ = []
    for family, (_, committed) in goldens.BUILDERS.items():
        files = _relative_files(rebuilt[family])
        _, mismatch, errors = filecmp.cmpfiles(rebuilt[family], committed, sorted(files), shallow=False)
        differ += [f"{family}: {name}" for name in mismatch + errors]
    if differ and goldens.platform_differences():
        pytest.skip(f"{len(differ)} goldens differ in the last digits on this platform "
                    f"({'; '.join(goldens.platform_differences())}): {differ}")
    assert not differ, ("regenerating changes committed goldens (run python -m pytest --update-golden and "
                        f"commit the result after reading the diff): {differ}")


@pytest.mark.parametrize("case", goldens.json_cases())
def test_committed_json_golden_is_keybakes_canonical_spelling(case):
    """Formatting alone, on any platform: loading an expected.json and saving it again gives the same bytes."""
    path = os.path.join(goldens.JSON_GOLDEN, case, "expected.json")
    with open(path, "rb") as f:
        committed = f.read()
    out = io.BytesIO()
    keybake.save(keybake.load(path), out, format="json")
    assert out.getvalue() == committed
