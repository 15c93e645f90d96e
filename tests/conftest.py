"""Shared fixtures: where the project and its console scripts live."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent


@pytest.fixture(scope="session")
def project_root() -> Path:
    """The repository root (dvc.yaml, params.yaml, profiles/, stages/)."""
    return ROOT


@pytest.fixture(scope="session")
def neuroplan_exe() -> str:
    """The ``neuroplan`` console script of the running interpreter's environment."""
    exe = BIN / "neuroplan"
    if not exe.exists():
        pytest.skip(f"{exe} not installed (pip install -e .)")
    return str(exe)
