"""Shared pytest configuration for keybake's tests.

``python -m pytest --update-golden`` first rewrites every golden file (the
JSON CLI cases under ``fixtures/golden/`` and the USD bakes under
``fixtures/usd/golden/``, see tests/goldens.py), then runs the tests as
usual; without it the golden tests only compare, byte for byte.

Property tests (hypothesis) are derandomized: every run of the suite, CI's
included, tries the same examples, so a green main stays green.  To explore
new examples, run with ``KEYBAKE_HYPOTHESIS_RANDOM=1`` (and, for the fuzz
tests, ``KEYBAKE_FUZZ_EXAMPLES=10000``); keep what it finds as an ``@example``.
"""
from __future__ import annotations

import os
import sys

import pytest

sys.path.insert(0, os.path.dirname(__file__))  # so test modules can `import helpers`

from helpers import unit_quats, tracks_strategy  # noqa: E402,F401  (re-exported for test modules)

from hypothesis import settings  # noqa: E402

settings.register_profile("keybake", derandomize=os.environ.get("KEYBAKE_HYPOTHESIS_RANDOM") != "1")
settings.load_profile("keybake")


def pytest_addoption(parser):
    parser.addoption("--update-golden", action="store_true", default=False,
                     help="Rewrite every golden file (fixtures/golden/*/expected.json, fixtures/usd/golden/*.usda, "
                          "fixtures/golden/platform.json) from the current CLI output before the tests run.")


def pytest_configure(config):
    if config.getoption("--update-golden"):
        import goldens

        written = goldens.regenerate()
        print(f"--update-golden: wrote {len(written)} golden files", file=sys.stderr)
    config.addinivalue_line("markers", "packaging: builds/installs keybake into a temporary venv "
                            "(runs in the normal suite; deselect with -m 'not packaging')")


@pytest.fixture
def rng():
    import numpy as np

    return np.random.default_rng(20240611)


@pytest.fixture
def update_golden(request) -> bool:
    """True under ``--update-golden``.  The families in tests/goldens.py are rebuilt before any test
    runs; a new family of golden files should register a builder there rather than write from a test."""
    return bool(request.config.getoption("--update-golden"))
