"""The verified hybrid planner on a simulator setup (SPEC §11): a TM's θ waypoints as the proposal.

:func:`neuroplan.planning.hybrid.plan_hybrid` knows neither the simulator nor the models; this
module gives it a checker for a :class:`~neuroplan.sim.Setup` and turns its plan into waypoints the
executor follows.

**Checker mode: tiered at the scene clearance** (``SphereChecker(cfg, cfg.clearance).tiered_validity``
with ``Scene.clear_of_obstacle`` as the exact test). Its verdicts are exactly PyBullet's "robot-box
distance > clearance" (2 cm on the default profile): the spheres accept what is surely clear,
reject what is surely within the clearance, and PyBullet decides only the rest. So a plan keeps
the same clearance the expert's planner keeps away from start and goal, which leaves room for the
position controller's lag when the plan is executed. Plain spheres at margin 0 can pass within
1-2 mm of the box, and the executed path then grazes it; the funnel (larger clearance, sphere
distances only) timed out more often. Table contact is ruled out by the spheres too
(``SphereChecker.table_validity``: every moving sphere above the table plane); self contact and
the cube are not checked. Table 2 counts robot-obstacle contact in ``c%``.

Setups without an obstacle use the joint limits only (``SphereChecker.validity(None, None)``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from neuroplan.codec import THETA_LOWER, THETA_UPPER
from neuroplan.config import PlannerConfig, SceneConfig
from neuroplan.planning.hybrid import HybridResult, plan_hybrid
from neuroplan.planning.rrt import plan_rrt_connect
from neuroplan.planning.smoothing import shortcut, time_parameterise
from neuroplan.sim.collision_check import SphereChecker, ValidityBatch

if TYPE_CHECKING:  # no pybullet import at module level
    from neuroplan.sim import Scene, Setup

CHECKER_MODE = "tiered"  # documented above; shown in the report


@dataclass(frozen=True)
class HybridPlan:
    """One hybrid query on a setup: the executable waypoints (None when it failed) and its record."""

    waypoints: np.ndarray | None  # (L, 7) time-parameterised, |dtheta| <= dq_max per joint per step
    result: HybridResult

    def record(self) -> dict[str, object]:
        """Per-episode columns: hybrid_status, hybrid_solved_by, hybrid_time_s, hybrid_repaired."""
        return {
            "hybrid_status": self.result.status,
            "hybrid_solved_by": self.result.solved_by or "",
            "hybrid_time_s": float(self.result.times.get("total", float("nan"))),
            "hybrid_repaired": int(self.result.repaired),
        }


class HybridPlanner:
    """``plan(scene, setup, proposal, seed)`` with one tiered checker reused across setups."""

    def __init__(self, scene_cfg: SceneConfig, planner_cfg: PlannerConfig, budget: float) -> None:
        self.scene_cfg = scene_cfg
        self.planner_cfg = planner_cfg
        self.budget = budget
        self.checker = SphereChecker(scene_cfg, scene_cfg.clearance)

    def validity(self, scene: Scene, setup: Setup) -> ValidityBatch:
        """The tiered checker for ``setup`` (:func:`setup_validity`)."""
        return setup_validity(self.checker, scene, setup)

    def plan(self, scene: Scene, setup: Setup, proposal: np.ndarray, seed: int) -> HybridPlan:
        """``proposal`` (K, 7) θ waypoints between ``setup.theta0`` and ``setup.theta_goal``."""
        valid = self.validity(scene, setup)
        res = plan_hybrid(
            setup.theta0,
            setup.theta_goal,
            np.asarray(proposal, dtype=np.float64),
            valid,
            self.planner_cfg,
            seed,
            THETA_LOWER,
            THETA_UPPER,
            self.budget,
        )
        waypoints = time_parameterise(res.path, self.scene_cfg.dq_max) if res.ok else None
        return HybridPlan(waypoints, res)

    def close(self) -> None:
        self.checker.close()


def setup_validity(checker: SphereChecker, scene: Scene, setup: Setup) -> ValidityBatch:
    """``is_valid_batch(thetas (N, 7)) -> (N,) bool`` for ``setup``, which is loaded into ``scene``:
    the tiered box check (PyBullet decides the close calls; joint limits only without a box) and
    ``SphereChecker.table_validity``, which keeps the plan off the table (as the expert's
    ``collision_free`` does)."""
    scene.load_setup(setup)
    table = checker.table_validity()
    if setup.obstacle_xyz is None:
        box = checker.validity(None, None)
    else:
        box = checker.tiered_validity(setup.obstacle_xyz, setup.obstacle_quat, scene.clear_of_obstacle)

    def is_valid_batch(thetas: np.ndarray) -> np.ndarray:
        ok = box(thetas)
        if ok.any():
            ok[ok] = table(np.atleast_2d(thetas)[ok])
        return ok

    return is_valid_batch


def sphere_rrt_waypoints(
    checker: SphereChecker, scene: Scene, setup: Setup, cfg: PlannerConfig, seed: int
) -> np.ndarray | None:
    """RRT-Connect + shortcut + time parameterisation on the tiered checker (edges checked in one
    batched call each): (L, 7) waypoints, or None on a timeout. The expert's pipeline with the fast
    checker in place of PyBullet's per-state ``collision_free``."""
    valid = setup_validity(checker, scene, setup)

    def single(theta: np.ndarray) -> bool:
        return bool(valid(np.asarray(theta, dtype=np.float64)[None])[0])

    res = plan_rrt_connect(
        setup.theta0, setup.theta_goal, single, cfg, seed, THETA_LOWER, THETA_UPPER, is_valid_batch=valid
    )
    if res.path is None:
        return None
    rng = np.random.default_rng(seed)
    path = shortcut(res.path, single, cfg.edge_resolution, cfg.shortcut_iterations, rng, valid)
    return time_parameterise(path, scene.cfg.dq_max)


__all__ = [
    "CHECKER_MODE",
    "HybridPlan",
    "HybridPlanner",
    "setup_validity",
    "sphere_rrt_waypoints",
]
