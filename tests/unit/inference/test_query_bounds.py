"""A query far outside the workspace is named as such, not blamed on the checkpoint (issue 14 item 7)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from neuroplan.errors import ArtifactError
from neuroplan.inference.queries import MAX_COORD_M, read_queries, write_queries
from neuroplan.sim import sample_setup


@pytest.mark.parametrize("column", ["obstacle_xyz", "goal_xyz"])
def test_huge_coordinate_is_named(scene, tmp_path: Path, column: str) -> None:
    s = sample_setup(scene, np.random.default_rng(0), with_obstacle=True)
    row = {
        "query_id": 7,
        "theta_start": s.theta0,
        "goal_xyz": s.goal_xyz,
        "goal_quat": s.goal_quat,
        "obstacle_xyz": s.obstacle_xyz,
        "obstacle_quat": s.obstacle_quat,
        "theta_goal": s.theta_goal,
    }
    path = write_queries(tmp_path / "q.parquet", [row])
    read_queries(path, scene.lower, scene.upper)  # the setup itself is fine
    row[column] = np.array([1e6, 0.0, 0.2])
    path = write_queries(tmp_path / "far.parquet", [row])
    with pytest.raises(ArtifactError) as info:
        read_queries(path, scene.lower, scene.upper)
    msg = str(info.value)
    assert column in msg and f"{MAX_COORD_M:g} m" in msg and "query_id 7" in msg and "\n" not in msg
