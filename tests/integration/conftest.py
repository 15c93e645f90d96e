"""Session fixture: one tiny-profile project with a finished ``dvc repro``, shared by the pipeline
tests and the fault-injection tests (the first repro is the expensive part, ~3 min on 2 cores)."""

from __future__ import annotations

import shutil

import pytest
from dvc_project import BIN, TinyProject, make_tiny_project


@pytest.fixture(scope="session")
def tiny_project(tmp_path_factory: pytest.TempPathFactory) -> TinyProject:
    if shutil.which("git") is None:
        pytest.skip("git is not installed")
    if not (BIN / "dvc").exists() or not (BIN / "neuroplan").exists():
        pytest.skip("dvc / neuroplan console scripts are not installed in this environment")
    p = make_tiny_project(tmp_path_factory.mktemp("pipeline"))
    if p.first.returncode != 0:
        pytest.fail(f"first dvc repro failed (exit {p.first.returncode}):\n{p.first.output[-6000:]}")
    return p
