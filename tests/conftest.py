"""Shared pytest configuration for keybake's tests.

``pytest --update-golden`` rewrites the expected outputs of the golden-file
cases under ``fixtures/golden/`` (see tests/test_golden.py); without it the
golden test only compares.
"""
from __future__ import annotations

import os
import sys

import pytest

sys.path.insert(0, os.path.dirname(__file__))  # so test modules can `import helpers`

from helpers import unit_quats, tracks_strategy  # noqa: E402,F401  (re-exported for test modules)


def pytest_addoption(parser):
    parser.addoption("--update-golden", action="store_true", default=False,
                     help="Rewrite fixtures/golden/*/expected.json from the current CLI output.")


def pytest_configure(config):
    config.addinivalue_line("markers", "packaging: builds/installs keybake into a temporary venv "
                            "(runs in the normal suite; deselect with -m 'not packaging')")


@pytest.fixture
def update_golden(request) -> bool:
    return bool(request.config.getoption("--update-golden"))


@pytest.fixture
def rng():
    import numpy as np

    return np.random.default_rng(20240611)
