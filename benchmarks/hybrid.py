"""Planning time per query: RRT-Connect with the PyBullet checker vs the sphere checker vs the hybrid.

Run: ``.venv/bin/python benchmarks/hybrid.py [--setups 60] [--seed 0] [--quick]``. Prints one table.

On obstacle setups from ``neuroplan.sim.sampling.sample_setup`` (the data generator's draw, no
planner screening), each query is timed for

* ``rrt_connect / pybullet``: the expert and baseline as used today (``expert_waypoints``: PyBullet
  ``collision_free`` with the clearance funnel, OMPL RRT-Connect, shortcut, time parameterisation);
* ``rrt_connect / spheres``: the same RRT-Connect + shortcut + time parameterisation on the sphere
  checker (contact margin 0), edges checked in one batched call each;
* ``hybrid / straight line``: :func:`neuroplan.planning.hybrid.plan_hybrid` with the straight
  joint line as the proposal (what a trajectory model's output would be replaced by), same checker;
* ``..., funnel``: the sphere checker keeping the scene clearance (2 cm) except near start and goal,
  where the margin narrows to their own distance (``SphereChecker.funnel_validity``, the expert's
  funnel on sphere distances);
* ``... spheres + pybullet``: the same two on the tiered checker (outer and inner spheres at the
  scene clearance, PyBullet ``clear_of_obstacle`` only where they disagree: exactly PyBullet's box
  verdict).

The planners run one after the other on each setup, so machine load hits all of them alike. Every
returned plan is then densified to 0.01 rad per joint and checked by PyBullet: ``contact-free``
counts plans with no box contact (distance > 0) in any state; ``fully free`` also excludes table and
self contact, which the sphere checker does not model; ``closest`` is the smallest box distance on
the plan (the expert keeps 2 cm where start and goal allow: executed paths closer than that graze).
"""

from __future__ import annotations

import argparse
import time
from collections import Counter
from collections.abc import Callable

import numpy as np

from neuroplan.codec import THETA_LOWER, THETA_UPPER
from neuroplan.config import PlannerConfig, SceneConfig
from neuroplan.data.trajectories import MARGIN_SLOPE, expert_waypoints
from neuroplan.planning import interpolate, plan_rrt_connect, shortcut, time_parameterise
from neuroplan.planning.hybrid import CHECK_STEP, plan_hybrid
from neuroplan.planning.smoothing import densify
from neuroplan.sim import Scene, Setup, sample_setup
from neuroplan.sim.collision_check import SphereChecker, ValidityBatch

PROPOSAL_WAYPOINTS = 12  # straight-line proposal: as many waypoints as a short TM output
Planner = Callable[[Setup, int], tuple[np.ndarray | None, str]]
ValidityFor = Callable[[Setup], ValidityBatch]
# --quick (`make bench`): every step runs, in seconds; the numbers mean little
QUICK = {"setups": 1}


def sphere_validity(checker: SphereChecker) -> ValidityFor:
    """The sphere checker alone (conservative: no PyBullet contact when it passes)."""
    return lambda setup: checker.validity(setup.obstacle_xyz, setup.obstacle_quat)


def funnel_validity(checker: SphereChecker, clearance: float) -> ValidityFor:
    """Spheres keeping ``clearance`` except near the ends (the expert's funnel, sphere distances)."""
    return lambda setup: checker.funnel_validity(
        setup.obstacle_xyz, setup.obstacle_quat, setup.theta0, setup.theta_goal, clearance, MARGIN_SLOPE
    )


def exact_validity(checker: SphereChecker, scene: Scene) -> ValidityFor:
    """Spheres at the scene clearance, PyBullet's ``clear_of_obstacle`` where they cannot tell."""

    def make(setup: Setup) -> ValidityBatch:
        scene.load_setup(setup)
        return checker.tiered_validity(setup.obstacle_xyz, setup.obstacle_quat, scene.clear_of_obstacle)

    return make


def sphere_rrt(validity_for: ValidityFor, cfg: PlannerConfig, dq_max: float) -> Planner:
    """RRT-Connect + shortcut + time parameterisation on a batched checker."""

    def plan(setup: Setup, seed: int) -> tuple[np.ndarray | None, str]:
        valid = validity_for(setup)

        def single(theta: np.ndarray) -> bool:
            return bool(valid(theta[None])[0])

        res = plan_rrt_connect(
            setup.theta0, setup.theta_goal, single, cfg, seed, THETA_LOWER, THETA_UPPER, is_valid_batch=valid
        )
        if res.path is None:
            return None, res.status
        rng = np.random.default_rng(seed)
        path = shortcut(res.path, single, cfg.edge_resolution, cfg.shortcut_iterations, rng, valid)
        return time_parameterise(path, dq_max), "ok"

    return plan


def hybrid_line(validity_for: ValidityFor, cfg: PlannerConfig) -> Planner:
    """The hybrid planner fed the straight joint line from start to goal."""

    def plan(setup: Setup, seed: int) -> tuple[np.ndarray | None, str]:
        valid = validity_for(setup)
        proposal = interpolate(setup.theta0, setup.theta_goal, n=PROPOSAL_WAYPOINTS)[1:-1]
        res = plan_hybrid(
            setup.theta0, setup.theta_goal, proposal, valid, cfg, seed, THETA_LOWER, THETA_UPPER
        )
        return res.path, res.status

    return plan


def pybullet_verdict(scene: Scene, setup: Setup, path: np.ndarray) -> tuple[bool, bool, float]:
    """(no box contact, no box/table/self contact, smallest box distance (m)) over every state of
    ``path`` at CHECK_STEP, by PyBullet."""
    scene.load_setup(setup)
    dense = densify(path, CHECK_STEP)
    closest = min(scene.obstacle_distance(theta) for theta in dense)
    box_free = closest > 0.0
    return box_free, box_free and all(scene.collision_free(theta, 0.0) for theta in dense), closest


def run(n_setups: int, seed: int) -> dict[str, dict[str, list]]:
    """Per planner: times (s), statuses, PyBullet verdicts of every query."""
    cfg, planner_cfg = SceneConfig(), PlannerConfig()
    contact, clearance = SphereChecker(cfg, 0.0), SphereChecker(cfg, cfg.clearance)
    rng = np.random.default_rng(np.random.SeedSequence(seed))
    out: dict[str, dict[str, list]] = {}
    with Scene(cfg) as scene:
        spheres, exact = sphere_validity(contact), exact_validity(clearance, scene)
        funnel = funnel_validity(contact, cfg.clearance)
        planners: dict[str, Planner] = {
            "rrt_connect / pybullet (today)": lambda s, k: expert_waypoints(scene, s, planner_cfg, k)[:2],
            "rrt_connect / spheres": sphere_rrt(spheres, planner_cfg, cfg.dq_max),
            "rrt_connect / spheres, funnel": sphere_rrt(funnel, planner_cfg, cfg.dq_max),
            "rrt_connect / spheres + pybullet": sphere_rrt(exact, planner_cfg, cfg.dq_max),
            "hybrid / straight line, spheres": hybrid_line(spheres, planner_cfg),
            "hybrid / straight line, spheres, funnel": hybrid_line(funnel, planner_cfg),
            "hybrid / straight line, spheres + pybullet": hybrid_line(exact, planner_cfg),
        }
        for name in planners:
            out[name] = {"time": [], "status": [], "box_free": [], "free": [], "closest": []}
        for k in range(n_setups):
            setup = sample_setup(scene, rng, with_obstacle=True)
            for name, plan in planners.items():
                scene.load_setup(setup)
                t0 = time.perf_counter()
                path, status = plan(setup, seed + k)
                out[name]["time"].append(time.perf_counter() - t0)
                out[name]["status"].append(status)
                if path is not None:
                    box_free, free, closest = pybullet_verdict(scene, setup, path)
                    out[name]["box_free"].append(box_free)
                    out[name]["free"].append(free)
                    out[name]["closest"].append(closest)
    contact.close()
    clearance.close()
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--setups", type=int, default=60, help="obstacle setups (queries)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--quick", action="store_true", help=f"tiny sizes: {QUICK}")
    args = parser.parse_args()
    if args.quick:  # flags given explicitly still win
        parser.set_defaults(**QUICK)
        args = parser.parse_args()
    out = run(args.setups, args.seed)
    print(
        "| planner | median ms | p95 ms | max ms | success | contact-free (PyBullet) | fully free "
        "| closest mm (median / min) | statuses |"
        "\n|---|---:|---:|---:|---:|---:|---:|---:|---|"
    )
    for name, r in out.items():
        ms = np.array(r["time"]) * 1e3
        n, solved = len(ms), len(r["box_free"])
        statuses = ", ".join(f"{s} {c}" for s, c in sorted(Counter(r["status"]).items()))
        closest = np.array(r["closest"]) * 1e3  # empty when nothing was solved (few setups)
        near = f"{np.median(closest):.1f} / {closest.min():.1f}" if solved else "-"
        print(
            f"| {name} | {np.median(ms):.1f} | {np.percentile(ms, 95):.1f} | {ms.max():.1f} | "
            f"{solved}/{n} | {sum(r['box_free'])}/{solved} | {sum(r['free'])}/{solved} | "
            f"{near} | {statuses} |"
        )


if __name__ == "__main__":
    main()
