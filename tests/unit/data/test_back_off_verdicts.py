"""The back-off search with sphere verdicts: each phase's batch holds every ray point the search can
then probe, and the verdicts change nothing but the number of exact queries."""

from __future__ import annotations

import numpy as np
import pytest

from neuroplan.data.transitions import _back_off


class Wall:
    """Toy scene: along the ray ``-t * e0`` from 0, ``t < depth`` is inside; records exact queries."""

    lower, upper = -np.ones(7) * 10, np.ones(7) * 10

    def __init__(self, depth: float) -> None:
        self.depth, self.probed, self.batched = depth, [], []

    def penetrates(self, theta: np.ndarray) -> bool:
        self.probed.append(float(-theta[0]))
        return -theta[0] < self.depth

    def half_known(self, points: np.ndarray) -> np.ndarray:
        """Sphere stand-in: the right verdict for every other point, the rest left open (0)."""
        t = -points[:, 0]
        self.batched += t.tolist()
        verdict = np.where(t < self.depth, -1, 1).astype(np.int8)
        verdict[::2] = 0
        return verdict


@pytest.mark.parametrize("resolution", [0.01, 0.015625, 0.1 / 3])
@pytest.mark.parametrize("depth", [0.0, 0.005, 0.3, 0.47, 0.9, 5.0])
def test_sphere_verdicts_change_only_the_query_count(resolution: float, depth: float) -> None:
    e0 = np.eye(7)[0]
    exact = Wall(depth)
    out = _back_off(exact, np.zeros(7), e0, resolution)
    assert set(exact.probed) <= set(_batched(depth, resolution))  # batches cover every probe
    partial = Wall(depth)
    got = _back_off(partial, np.zeros(7), e0, resolution, partial.half_known)
    assert (out is None and got is None) or np.array_equal(out, got)
    assert set(partial.probed) <= set(partial.batched)  # PyBullet only where the spheres were asked
    assert len(partial.probed) <= len(exact.probed)


def _batched(depth: float, resolution: float) -> list[float]:
    """Every ray parameter the sphere batches cover for this wall."""
    wall = Wall(depth)
    _back_off(wall, np.zeros(7), np.eye(7)[0], resolution, wall.half_known)
    return wall.batched
