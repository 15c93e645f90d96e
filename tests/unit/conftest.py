"""Unit-test fixtures shared across the package mirrors."""

from __future__ import annotations

from collections.abc import Iterator

import pytest

from neuroplan.config import SceneConfig
from neuroplan.sim import Scene


@pytest.fixture(scope="module")
def scene() -> Iterator[Scene]:
    """A real default-config Scene, one per test module (a module may override it)."""
    with Scene(SceneConfig()) as s:
        yield s
