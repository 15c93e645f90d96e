"""Session fixtures: one tiny-profile project with a finished ``dvc repro``, shared by the pipeline
tests and the fault tests that need every stage (its first repro is the suite's critical path:
~35 stages, each mostly process start-up); the pipeline tests' follow-up repros, run on a clone;
and a second tiny project that runs only the data and FM/IM stages, for the fault tests on those.

The two projects are built in different pytest-xdist workers (tests/conftest.py groups a test by
whether it uses ``tiny_project``), so the data project and its fault tests run beside the long
first repro instead of after it."""

from __future__ import annotations

import shutil
from collections.abc import Iterator
from concurrent.futures import Future, ThreadPoolExecutor

import pytest
from dvc_project import BIN, Followups, TinyProject, clone_project, make_tiny_project, run_followups

FOLLOWUPS = "pipeline_followups"
# The data project's stages (and the ones above them): what the shard, store and kill faults touch.
DATA_TARGETS = ("train_fm", "train_im", "evaluate_fm_im")


def _require_tools() -> None:
    """Skip when git or the venv's dvc / neuroplan scripts are missing (a project needs all three)."""
    if shutil.which("git") is None:
        pytest.skip("git is not installed")
    if not (BIN / "dvc").exists() or not (BIN / "neuroplan").exists():
        pytest.skip("dvc / neuroplan console scripts are not installed in this environment")


@pytest.fixture(scope="session")
def _background() -> Iterator[ThreadPoolExecutor]:
    with ThreadPoolExecutor(max_workers=1, thread_name_prefix="followups") as pool:
        yield pool


@pytest.fixture(scope="session")
def tiny_project(
    request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory, _background: ThreadPoolExecutor
) -> TinyProject:
    _require_tools()
    p = make_tiny_project(tmp_path_factory.mktemp("pipeline"))
    if p.first.returncode != 0:
        pytest.fail(f"first dvc repro failed (exit {p.first.returncode}):\n{p.first.output[-6000:]}")
    # The follow-ups are single-threaded stage processes, like the fault tests that come first in
    # this worker: started now, they use the core the other test group has finished with. The clone
    # is made here, before any fault test touches the original.
    if any(FOLLOWUPS in item.fixturenames for item in request.session.items):
        clone = clone_project(p, tmp_path_factory.mktemp("followups"))
        p.followups = _background.submit(run_followups, clone)
    return p


@pytest.fixture(scope="session")
def pipeline_followups(tiny_project: TinyProject, tmp_path_factory: pytest.TempPathFactory) -> Followups:
    started: Future | None = tiny_project.followups
    if started is None:
        return run_followups(clone_project(tiny_project, tmp_path_factory.mktemp("followups")))
    return started.result()


@pytest.fixture(scope="session")
def data_project(tmp_path_factory: pytest.TempPathFactory) -> TinyProject:
    """A tiny-profile project with only :data:`DATA_TARGETS` (and transitions) reproduced."""
    _require_tools()
    p = make_tiny_project(tmp_path_factory.mktemp("data"), DATA_TARGETS)
    if p.first.returncode != 0:
        pytest.fail(f"dvc repro {' '.join(DATA_TARGETS)} failed:\n{p.first.output[-6000:]}")
    return p
