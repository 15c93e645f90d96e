"""The contact search behind colliding transitions: a clear start less than a step from the box."""

from __future__ import annotations

import numpy as np
import pytest

from neuroplan.config import SceneConfig
from neuroplan.data.transitions import _back_off, _contact_start
from neuroplan.sim import Scene, sample_setup

CFG = SceneConfig()


@pytest.fixture(scope="module")
def scene() -> Scene:
    with Scene(CFG) as s:
        yield s


def test_contact_start_is_clear_and_one_step_from_penetration(scene: Scene) -> None:
    rng = np.random.default_rng(0)
    found = 0
    for seed in range(12):
        setup = sample_setup(scene, np.random.default_rng(seed), with_obstacle=True)
        scene.load_setup(setup)
        start = _contact_start(scene, rng, setup, CFG.dq_max)
        if start is None:
            continue
        theta, direction = start
        found += 1
        assert not scene.penetrates(theta)
        assert np.abs(direction).max() == pytest.approx(1.0)
        # Somewhere within one full step back along the direction, the arm penetrates the box.
        ahead = [np.clip(theta + t * direction, scene.lower, scene.upper) for t in np.linspace(0, CFG.dq_max, 41)]
        assert any(scene.penetrates(a) for a in ahead)
    assert found >= 8


def test_back_off_bisects_to_the_resolution() -> None:
    """Pure search logic on a toy half-space (t < 0.3 along the ray is "inside"): the answer lies in
    [0.3, 0.3 + resolution]; a ray that never clears gives None."""

    class Wall:
        lower, upper = -np.ones(7) * 10, np.ones(7) * 10

        @staticmethod
        def penetrates(theta: np.ndarray) -> bool:
            return -theta[0] < 0.3  # the ray is inside - t * e0 from 0: t < 0.3 is inside

    e0 = np.eye(7)[0]
    out = _back_off(Wall(), np.zeros(7), e0, 0.01)
    assert 0.3 <= -out[0] <= 0.31
    assert _back_off(Wall(), np.zeros(7), -e0, 0.01) is None  # moving away from the exit never clears
