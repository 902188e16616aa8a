"""Shared paths of the Python tests: the repository's committed runs and fixtures."""

from __future__ import annotations

import pathlib

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[3]
RESULTS = ROOT / "results"
FIXTURES = ROOT / "crates" / "sim" / "tests" / "fixtures"


@pytest.fixture
def root() -> pathlib.Path:
    return ROOT
