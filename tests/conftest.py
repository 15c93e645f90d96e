"""Shared fixtures: where the project and its console scripts live; the two test groups."""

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


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    """Two groups for ``pytest -n 2 --dist loadgroup`` (``make test``): the tests on the tiny-profile
    project, which share one ``dvc repro`` (minutes, mostly single-threaded process start-up), and
    all others, which share the tiny datasets. Each group runs whole in one worker, so no session
    fixture is built twice, and the other tests run beside the repro instead of after it."""
    for item in items:
        group = "pipeline" if "tiny_project" in getattr(item, "fixturenames", ()) else "rest"
        item.add_marker(pytest.mark.xdist_group(group))
