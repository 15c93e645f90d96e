"""Fixtures of the planner tests."""

from __future__ import annotations

from collections.abc import Iterator

import pytest

from neuroplan.config import PlannerConfig, SceneConfig
from neuroplan.planner.checker import HybridPlanner


@pytest.fixture(scope="module")
def hybrid() -> Iterator[HybridPlanner]:
    """The verified hybrid planner on the default scene, one per test module."""
    p = HybridPlanner(SceneConfig(), PlannerConfig(), budget=1.0)
    yield p
    p.close()
