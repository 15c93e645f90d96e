"""``neuroplan plan --verify``: each query's TM plan through the verified hybrid planner (SPEC §11).

The TM's θ waypoints are the proposal of :class:`neuroplan.evaluation.hybrid.HybridPlanner` (tiered
checker: PyBullet's "robot-box distance > scene clearance" verdicts). A solved query's rows are its
verified path, ``theta_start`` .. ``theta_goal`` inclusive (at least 2 rows; the straight joint line
between consecutive rows passed the dense check at <= 0.01 rad per joint). A query that failed gets
one row with NaN ``theta`` / ``ef_xyz`` / ``mgt`` and its failure status: never a colliding path.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
from rich.progress import Progress

from neuroplan.config import PlannerConfig
from neuroplan.evaluation.hybrid import HybridPlanner

if TYPE_CHECKING:
    from neuroplan.inference.queries import QueryBatch
    from neuroplan.sim import Scene


@dataclass
class PlanRows:
    """Rows of a plan file being built (R rows)."""

    query_id: list[int] = field(default_factory=list)
    waypoint: list[int] = field(default_factory=list)
    theta: list[np.ndarray] = field(default_factory=list)  # (7,) each
    ef_xyz: list[np.ndarray] = field(default_factory=list)  # (3,) each
    mgt: list[float] = field(default_factory=list)
    status: list[str] = field(default_factory=list)
    solved_by: list[str | None] = field(default_factory=list)

    def add(self, qid: int, theta: np.ndarray, ef: np.ndarray, mgt: np.ndarray, status: str, by: str | None):
        """Append one query's ``theta`` (K, 7), ``ef`` (K, 3), ``mgt`` (K,) rows."""
        k = len(theta)
        self.query_id += [qid] * k
        self.waypoint += list(range(k))
        self.theta += list(theta)
        self.ef_xyz += list(ef)
        self.mgt += [float(m) for m in mgt]
        self.status += [status] * k
        self.solved_by += [by] * k

    def arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(query_id (R,), waypoint (R,), theta (R, 7), ef_xyz (R, 3), mgt (R,))."""
        return (
            np.asarray(self.query_id, np.int64),
            np.asarray(self.waypoint, np.int32),
            np.asarray(self.theta, np.float64).reshape(-1, 7),
            np.asarray(self.ef_xyz, np.float64).reshape(-1, 3),
            np.asarray(self.mgt, np.float64),
        )


def verified_rows(
    scene: Scene,
    batch: QueryBatch,
    theta_goal: np.ndarray,
    proposals: np.ndarray,
    planner_cfg: PlannerConfig,
    budget: float,
    seed: int = 0,
    progress: bool = False,
) -> PlanRows:
    """Hybrid-plan every query: ``theta_goal`` (N, 7), ``proposals`` (N, K, 7) the TM's θ waypoints.

    Query i uses RRT-Connect seed ``seed + i``; ``budget`` (s) bounds each query.
    """
    from neuroplan.sim import Setup

    planner = HybridPlanner(scene.cfg, planner_cfg, budget)
    rows = PlanRows()
    with Progress(disable=not progress, transient=True) as bar:
        task = bar.add_task("verifying", total=len(batch))
        for i in range(len(batch)):
            obs = batch.has_obstacle[i]
            setup = Setup(
                batch.theta_start[i],
                batch.goal_xyz[i],
                batch.goal_quat[i],
                batch.obstacle_xyz[i] if obs else None,
                batch.obstacle_quat[i] if obs else None,
                theta_goal[i],
            )
            res = planner.plan(scene, setup, proposals[i], seed + i).result
            qid = int(batch.query_id[i])
            if res.ok:
                ef = np.stack([scene.fk(q)[0] for q in res.path])
                mgt = np.zeros(len(res.path))
                mgt[-1] = 1.0  # the magnet switches on at the goal
                rows.add(qid, res.path, ef, mgt, res.status, res.solved_by)
            else:
                rows.add(qid, np.full((1, 7), np.nan), np.full((1, 3), np.nan), [np.nan], res.status, None)
            bar.advance(task)
    planner.close()
    return rows


__all__ = ["PlanRows", "verified_rows"]
