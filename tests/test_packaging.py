"""Packaging (SPEC §1): one import package ``keybake``, no top-level ``core``/``cli``."""
from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import venv

import pytest

from helpers import ARM, REPO

pytestmark = pytest.mark.packaging


def _py(code, python=sys.executable, cwd=None):
    return subprocess.run([python, "-c", code], capture_output=True, text=True, timeout=120, cwd=cwd)


def test_import_keybake_does_not_import_click():
    proc = _py("import sys, keybake; keybake.resample; print('click' in sys.modules)")
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "False"


def test_version_flag_and_python_dash_m_help_work():
    import keybake

    exe = os.path.join(os.path.dirname(sys.executable), "keybake")
    proc = subprocess.run([exe, "--version"], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0 and keybake.__version__ in proc.stdout
    proc = subprocess.run([sys.executable, "-m", "keybake", "--help"], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0
    for command in ("resample", "convert", "inspect", "diff"):
        assert command in proc.stdout


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    """A regular (non-editable) install of the repository into a fresh venv, offline."""
    root = tmp_path_factory.mktemp("pkg")
    src = root / "src"
    # copy the tree without build leftovers so the install sees only tracked layout
    shutil.copytree(REPO, src, ignore=shutil.ignore_patterns(".git", "*.egg-info", "build", "dist", "__pycache__",
                                                             ".hypothesis", ".pytest_cache", "bench"))
    env_dir = root / "venv"
    venv.EnvBuilder(system_site_packages=True, with_pip=False).create(env_dir)
    py = str(env_dir / "bin" / "python")
    # the test venv has pip and setuptools; run its pip against the new interpreter's prefix
    proc = subprocess.run([sys.executable, "-m", "pip", "--python", py, "install", "--no-deps", "--no-build-isolation",
                           "--no-index", "--quiet", str(src)], capture_output=True, text=True, timeout=300)
    if proc.returncode != 0 and "bdist_wheel" in proc.stdout + proc.stderr:
        # setuptools < 70.1 without the `wheel` package cannot build a wheel offline; a plain
        # setuptools install runs the same package-dir mapping (build_py) into the venv
        proc = subprocess.run([py, "-c", "import setuptools; setuptools.setup()", "--quiet", "install",
                               "--single-version-externally-managed", "--record", str(root / "record.txt")],
                              capture_output=True, text=True, timeout=300, cwd=str(src))
    assert proc.returncode == 0, proc.stdout + proc.stderr
    site = _py("import sysconfig; print(sysconfig.get_paths()['purelib'])", python=py).stdout.strip()
    return dict(python=py, bin=str(env_dir / "bin"), site=site, root=root)


def _run_outside(installed, code):
    # run from an empty folder so the repository checkout cannot be imported by accident
    return _py(code, python=installed["python"], cwd=str(installed["root"]))


def test_installed_copy_provides_keybake_and_its_subpackages(installed):
    proc = _run_outside(installed, "import keybake, keybake.cli, keybake.formats, keybake.cli.main; "
                                   "print(keybake.__file__)")
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip().startswith(installed["site"]), "imported a copy other than the installed one"


@pytest.mark.parametrize("name", ["core", "cli"])
def test_installed_copy_has_no_top_level_core_or_cli(installed, name):
    assert not os.path.exists(os.path.join(installed["site"], name))
    proc = _run_outside(installed, f"import {name}")
    assert proc.returncode != 0 and "ModuleNotFoundError" in proc.stderr


def test_installed_copy_ships_the_json_schema(installed):
    proc = _run_outside(installed, "import json, importlib.resources as r; "
                                   "s = json.loads(r.files('keybake').joinpath('schema/keybake.schema.json').read_text()); "
                                   "print(type(s).__name__)")
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "dict"


def test_installed_console_script_resamples_the_bundled_example(installed, tmp_path):
    out = tmp_path / "out.json"
    proc = subprocess.run([os.path.join(installed["bin"], "keybake"), "resample", ARM, "-o", str(out), "--fps", "48"],
                          capture_output=True, text=True, timeout=120, cwd=str(tmp_path))
    assert proc.returncode == 0, proc.stderr
    doc = json.loads(out.read_text())
    assert doc["tracks"][0]["times"] == [0.5 * k for k in range(49)]


#: Installed only by the test (or plot) extra: the library must never need them.
TEST_ONLY = ("scipy", "pytransform3d", "hypothesis", "matplotlib", "distributed", "pytest")


def test_the_library_runs_every_method_and_reduce_without_the_test_extras():
    """`pip install .` does not bring scipy & co.: resampling by every method, reducing and writing USD must
    not import them (found: the reduce fit imported scipy at `import keybake`)."""
    code = f"""
import sys, tempfile, os, keybake
anim = keybake.load({ARM!r})
for name in keybake.methods.METHODS:
    if name != "source":
        keybake.resample(anim, fps=24, method=name)
keybake.reduce(keybake.resample(anim, fps=60))
keybake.save(anim, os.path.join(tempfile.mkdtemp(), "out.usda"))
import keybake.cli.main
print(sorted({{m.split('.')[0] for m in sys.modules}} & set({TEST_ONLY!r})))
"""
    proc = _py(code)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "[]"
