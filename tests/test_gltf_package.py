"""The glTF format package: a cheap declaration, and fixtures that are what their script makes."""
from __future__ import annotations

import filecmp
import importlib.util
import os
import subprocess
import sys

from gltfhelpers import FIXTURES


def test_declaration_is_cheap_and_matches_the_options():
    code = ("import sys, keybake; from keybake.formats import FORMATS; f = FORMATS['gltf']; "
            "print('pygltflib' in sys.modules, f.extensions, [o.name for o in f.reader_options], "
            "[(o.name, o.choices) for o in f.writer_options])")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.strip()
    assert out == ("False ('.gltf', '.glb') ['animation', 'tcps'] "
                   "[('gltf_interpolation', ('linear', 'step', 'cubicspline'))]")


def test_committed_fixtures_are_what_make_fixtures_writes(tmp_path):
    spec = importlib.util.spec_from_file_location("make_gltf_fixtures", os.path.join(FIXTURES, "make_fixtures.py"))
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    module.main(str(tmp_path))
    made = sorted(os.listdir(tmp_path))
    assert made == sorted(f for f in os.listdir(FIXTURES) if f.endswith((".gltf", ".glb", ".bin")))
    for name in made:
        assert filecmp.cmp(tmp_path / name, os.path.join(FIXTURES, name), shallow=False), name


def test_validator_fixture_skips_with_a_reason_without_node(monkeypatch):
    import pytest

    import gltfhelpers

    monkeypatch.setattr(gltfhelpers.shutil, "which", lambda tool: None if tool == "node" else "/usr/bin/" + tool)
    with pytest.raises(pytest.skip.Exception, match="node is not on PATH"):
        gltfhelpers.install_validator()
