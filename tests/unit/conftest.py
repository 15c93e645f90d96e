"""Unit-test fixtures shared across the package mirrors."""

from __future__ import annotations

from collections.abc import Iterator

import pytest

from neuroplan.config import SceneConfig
from neuroplan.sim import Scene


@pytest.fixture(scope="session")
def ray_instance() -> Iterator[None]:
    """One real local Ray instance (2 CPUs) for the whole session; executors reuse it."""
    ray = pytest.importorskip("ray")
    ray.init(address="local", num_cpus=2, include_dashboard=False, log_to_driver=False)
    yield
    ray.shutdown()


@pytest.fixture(scope="module")
def scene() -> Iterator[Scene]:
    """A real default-config Scene, one per test module (a module may override it)."""
    with Scene(SceneConfig()) as s:
        yield s
