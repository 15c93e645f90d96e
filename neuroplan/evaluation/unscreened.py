"""The unscreened evaluation set (SPEC §11): obstacle setups with no planner in the loop.

The TM test set keeps only setups that the RRT-Connect expert solved and executed cleanly
(:mod:`neuroplan.data.trajectories`), so a planner's success there is partly by construction. This
set draws setups from the same distribution, :func:`neuroplan.sim.sample_setup` with an obstacle
(start collision-free, goal configuration by IK, collision-free), and keeps every one: no planner,
no execution, no rejection besides the sampler's own IK retries.

Stored in the trajectory schema (``neuroplan.data.schema.TRAJECTORY_SCHEMA``) as 2-state
trajectories: ``states`` = [s_0, s_T] (s_0 the setup's start state, s_T ``Scene.goal_state``: goal
configuration, magnet on, cube attached), one all-zero action, ``length`` 2, ``theta_goal`` the
sampler's goal configuration; ``read_trajectories`` / ``read_theta_goal`` read it like the TM
test set, and ``Trajectories.endpoints()`` gives the planners' queries. One shard,
``part-00000.parquet``; byte-identical for the same scene params, seed and count. (This module
lives in ``evaluation``, not ``data``: the dataset generators' code hash covers ``neuroplan/data``,
and an evaluation set must not make D1-D3's shards look stale.)
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pyarrow as pa

from neuroplan.codec import ACTION_DIM
from neuroplan.config import SceneConfig
from neuroplan.data.schema import trajectories_table, write_part
from neuroplan.seeding import seed_sequence

UNSCREENED_SEED_KEY = "unscreened"


def unscreened_table(scene_cfg: SceneConfig, n: int, seed: int) -> pa.Table:
    """``n`` obstacle setups as 2-state trajectories (traj_id 0 .. n-1), drawn from ``seed``."""
    from neuroplan.sim import Scene, sample_setup

    rng = np.random.default_rng(seed_sequence(seed, UNSCREENED_SEED_KEY))
    rows = []
    with Scene(scene_cfg) as scene:
        for k in range(n):
            setup = sample_setup(scene, rng, with_obstacle=True)
            s0 = scene.load_setup(setup)
            sT = scene.goal_state(setup)
            rows.append(
                {
                    "traj_id": k,
                    "has_obstacle": True,
                    "theta_goal": setup.theta_goal,
                    "states": np.stack([s0, sT]),  # (2, 29)
                    "actions": np.zeros((1, ACTION_DIM)),
                }
            )
    return trajectories_table(rows)


def write_unscreened(out_dir: Path, scene_cfg: SceneConfig, n: int, seed: int) -> dict[str, dict]:
    """Write the set's one shard under ``out_dir``; returns its checksum record for meta.json."""
    from neuroplan.data.shards import shard_records

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    for stale in out_dir.glob("part-*.parquet"):
        stale.unlink()
    write_part(out_dir / "part-00000.parquet", unscreened_table(scene_cfg, n, seed), {"shard": 0})
    return shard_records(out_dir, 1)


__all__ = ["unscreened_table", "write_unscreened"]
