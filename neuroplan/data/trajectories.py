"""Expert trajectory datasets D3 and the TM test set (SPEC §4).

The expert plans collision-free in joint space with OMPL RRT-Connect (edges checked every
``edge_resolution`` rad), shortcut-smooths the path, time-parameterises it into env steps with
|dtheta| <= dq_max, executes it in the simulator one env step per waypoint and finishes with a
magnet-on step. A trajectory is kept only if the executed run never touches the obstacle, leaves
the cube where it lies until the magnet step (position control lags the plan, and 17 % of runs on
the default profile grazed the cube on the final descent and pushed it), ends with the cube
attached and has at most ``max_states`` states; rejections are counted by reason.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np
import pyarrow as pa

from neuroplan.codec import STATE, encode_action
from neuroplan.config import PlannerConfig, SceneConfig
from neuroplan.errors import NeuroplanError

REJECT_REASONS = (
    "no_ik",
    "planner_exhausted",
    "too_long",
    "collision",
    "contact",
    "cube_disturbed",
    "not_attached",
)
_CHECKERS: dict[str, object] = {}  # per process: see _sphere_checker
_PLANNER_REJECTION = {"exhausted": "planner_exhausted"}
# The expert is bounded by planner.max_iterations alone, so D3 is a pure function of its seeds. Its
# clock is only a runaway guard far above any real query (tens of ms to a few s), and running into
# it is an error, never a rejection: with planner.timeout (10 s) as the clock, a heavily loaded
# machine once recorded a timeout where an idle one planned (tiny D3, shard 2).
EXPERT_CLOCK_S = 600.0
_G_XYZ = STATE["g_xyz"].slice
MARGIN_SLACK = 1e-3  # m: the start and goal stay strictly valid under the expert's clearance
MARGIN_SLOPE = 0.15  # m per rad: how fast the expert's clearance grows away from start and goal
CUBE_DISTURB_TOL = 1e-3  # m: the cube centre may move this much (contact jitter) before the magnet step


@dataclass(frozen=True)
class TrajectoryJob:
    """A trajectory dataset to generate (picklable)."""

    scene: SceneConfig
    planner: PlannerConfig
    n_total: int
    shard_size: int
    obstacle_fraction: float
    max_states: int

    @property
    def n_shards(self) -> int:
        return -(-self.n_total // self.shard_size)

    def shard_rows(self, index: int) -> int:
        """Rows of shard ``index``: ``shard_size`` except for a shorter last shard."""
        return min((index + 1) * self.shard_size, self.n_total) - index * self.shard_size

    def obstacle_quota(self, index: int) -> tuple[int, int]:
        """(with obstacle, without) counts of shard ``index``; exact over the dataset."""
        lo, hi = index * self.shard_size, min((index + 1) * self.shard_size, self.n_total)

        def owned(j: int) -> int:
            return int(np.floor(self.obstacle_fraction * j + 1e-9))

        obs = owned(hi) - owned(lo)
        return obs, (hi - lo) - obs


@dataclass(frozen=True)
class ExpertResult:
    """An executed expert run; ``reason`` is None when it is kept."""

    reason: str | None
    states: np.ndarray | None = None  # (L, 29)
    actions: np.ndarray | None = None  # (L-1, 8)


def expert_clearance(scene, setup, margin: float) -> Callable[[np.ndarray], float]:
    """The obstacle distance the expert keeps at a configuration: ``clearance(theta) -> m``.

    ``margin`` away from the endpoints; near the start and the goal, which may lie closer to the box,
    a funnel: their own distance (less a slack, so they stay valid) plus ``MARGIN_SLOPE`` per radian
    of joint-space distance (max-norm) from them. Never below the scene's clearance.

    Imitating a path that grazes the box at the planning clearance (2 cm; the median expert path on
    the default profile came within 2.2 cm) fails with any error above 2 cm; a wider berth is what
    makes the expert's paths learnable (docs/DECISIONS.md).
    """
    base = scene.cfg.clearance
    if margin <= base or not setup.has_obstacle:
        return lambda _theta: base
    c0 = scene.obstacle_distance(setup.theta0) - MARGIN_SLACK
    cg = scene.obstacle_distance(setup.theta_goal) - MARGIN_SLACK
    th0, thg = np.asarray(setup.theta0), np.asarray(setup.theta_goal)

    def clearance(theta: np.ndarray) -> float:
        near = min(
            c0 + MARGIN_SLOPE * np.abs(theta - th0).max(), cg + MARGIN_SLOPE * np.abs(theta - thg).max()
        )
        return float(max(base, min(margin, near)))

    return clearance


def expert_validity(scene, setup, cfg: PlannerConfig) -> tuple[Callable, Callable | None]:
    """The expert's ``(valid(theta (7,)) -> bool, batch(thetas (N, 7)) -> (N,) bool or None)``.

    ``cfg.checker`` "pybullet": :func:`expert_clearance`'s funnel on PyBullet distances plus table
    and self contact, one state per call. "spheres": the same funnel on the sphere checker's
    distances (conservative: spheres contain the arm) plus its table check, batched; self contact
    is left to the execution, which rejects a run that touches itself.
    """
    if cfg.checker == "pybullet":
        clearance = expert_clearance(scene, setup, cfg.margin)
        return (lambda theta: scene.collision_free(theta, clearance(theta))), None
    checker = _sphere_checker(scene.cfg)
    table = checker.table_validity()
    if setup.has_obstacle:
        margin = max(cfg.margin, scene.cfg.clearance)
        box = checker.funnel_validity(
            setup.obstacle_xyz, setup.obstacle_quat, setup.theta0, setup.theta_goal, margin, MARGIN_SLOPE
        )
    else:
        box = checker.validity(None, None)

    def batch(thetas: np.ndarray) -> np.ndarray:
        ok = box(thetas)
        if ok.any():
            ok[ok] = table(np.atleast_2d(thetas)[ok])
        return ok

    return (lambda theta: bool(batch(np.asarray(theta, dtype=np.float64)[None])[0])), batch


def _sphere_checker(scene_cfg: SceneConfig):
    """One sphere checker per scene config and process (margin: the scene's clearance)."""
    from neuroplan.sim.collision_check import SphereChecker

    key = repr(scene_cfg)  # the config holds lists: not hashable itself
    if key not in _CHECKERS:
        _CHECKERS[key] = SphereChecker(scene_cfg, scene_cfg.clearance)
    return _CHECKERS[key]


def candidate_seed(seed: int, k: int) -> int:
    """Seed of the expert's ``k``-th candidate plan: ``seed`` itself for k = 0 (one candidate is
    the plain expert), SeedSequence-derived from (seed, k) otherwise."""
    if k == 0:
        return seed
    return int(np.random.SeedSequence([seed, k]).generate_state(1, dtype=np.uint32)[0] >> 1)


def expert_waypoints(scene, setup, cfg: PlannerConfig, seed: int) -> tuple[np.ndarray | None, str, float]:
    """RRT-Connect + shortcut + time parameterisation: (L, 7) waypoints or None, status, plan time.

    With ``cfg.candidates`` = k > 1 the query is planned k times (seeds :func:`candidate_seed`) and
    the shortest shortcut path in joint space is kept: RRT-Connect picks a side of the box at
    random, and a model regressing on such data learns the average of the sides (docs/DECISIONS.md).
    """
    from neuroplan.planning import plan_rrt_connect, shortcut, time_parameterise
    from neuroplan.planning.smoothing import path_length

    scene.load_setup(setup)  # the collision checker must see this setup's obstacle
    valid, batch = expert_validity(scene, setup, cfg)
    clock = replace(cfg, timeout=EXPERT_CLOCK_S)
    best, status, plan_time = None, "exhausted", 0.0
    for k in range(cfg.candidates):
        s = candidate_seed(seed, k)
        res = plan_rrt_connect(
            setup.theta0, setup.theta_goal, valid, clock, s, scene.lower, scene.upper, is_valid_batch=batch
        )
        if res.status == "timeout":
            raise NeuroplanError(
                f"expert RRT-Connect ran {EXPERT_CLOCK_S:.0f} s without spending its "
                f"{cfg.max_iterations} iterations (seed {s}); lower planner.max_iterations"
            )
        plan_time += res.time_s
        if res.path is None:
            status = res.status if best is None else "ok"
            continue
        rng = np.random.default_rng(s)
        path = shortcut(res.path, valid, cfg.edge_resolution, cfg.shortcut_iterations, rng, batch)
        if best is None or path_length(path) < path_length(best):
            best, status = path, "ok"
    if best is None:
        return None, status, plan_time
    return time_parameterise(best, scene.cfg.dq_max), "ok", plan_time


def execute_expert(
    scene, setup, waypoints: np.ndarray, max_states: int, settle_tol: float = 0.01
) -> ExpertResult:
    """Execute (L, 7) waypoints one env step each, settle on the goal, switch the magnet on; record."""
    if len(waypoints) + 1 > max_states:
        return ExpertResult("too_long")
    states = [scene.load_setup(setup)]
    actions = []
    dq = scene.cfg.dq_max
    goal = waypoints[-1]

    def advance(target: np.ndarray, dmgt: int) -> str | None:
        dtheta = np.clip(target - states[-1][:7], -dq, dq)
        res = scene.step(dtheta, dmgt)
        states.append(res.state)
        actions.append(encode_action(dtheta, dmgt))
        if res.collided:
            return "collision"
        # The planner checks the box only; the executed arm may still touch the table or itself.
        return "contact" if res.table_contact or res.self_collision else None

    for target in waypoints[1:]:
        if fault := advance(target, 0):
            return ExpertResult(fault)
    # Position control lags; spend the spare states (if any) settling on the goal before the magnet step.
    while len(states) < max_states - 1 and np.abs(states[-1][:7] - goal).max() > settle_tol:
        if fault := advance(goal, 0):
            return ExpertResult(fault)
    cube = np.array([st[_G_XYZ] for st in states])  # (L, 3)
    if np.linalg.norm(cube - setup.goal_xyz, axis=1).max() > CUBE_DISTURB_TOL:
        return ExpertResult("cube_disturbed")
    if fault := advance(goal, 1):
        return ExpertResult(fault)
    if not scene.attached:
        return ExpertResult("not_attached")
    return ExpertResult(None, np.array(states), np.array(actions))


def generate_trajectory_shard(
    job: TrajectoryJob, index: int, seed: np.random.SeedSequence
) -> tuple[pa.Table, dict]:
    """Shard ``index``: (table, stats with kept counts, rejections by reason, plan times)."""
    from neuroplan.data.schema import trajectories_table
    from neuroplan.sim import Scene, sample_setup

    rng = np.random.default_rng(seed)
    n_obs, n_free = job.obstacle_quota(index)
    left = {True: n_obs, False: n_free}
    rejected: Counter[str] = Counter()
    rows, attempts = [], 0
    with Scene(job.scene) as scene:
        while left[True] > 0 or left[False] > 0:
            attempts += 1
            if attempts > 100 * job.shard_size:
                raise NeuroplanError(f"trajectory shard {index}: too many rejections {dict(rejected)}")
            with_obstacle = left[True] > 0 and (
                left[False] == 0 or rng.random() < left[True] / sum(left.values())
            )
            try:
                setup = sample_setup(scene, rng, with_obstacle=with_obstacle)
            except NeuroplanError:
                rejected["no_ik"] += 1
                continue
            # Plan time is wall-clock: it stays out of the shard (whose bytes must be reproducible).
            waypoints, status, _ = expert_waypoints(scene, setup, job.planner, int(rng.integers(2**31)))
            if waypoints is None:
                rejected[_PLANNER_REJECTION.get(status, "no_ik")] += 1
                continue
            result = execute_expert(scene, setup, waypoints, job.max_states)
            if result.reason is not None:
                rejected[result.reason] += 1
                continue
            left[with_obstacle] -= 1
            rows.append(
                {
                    "traj_id": index * 1_000_000 + len(rows),
                    "has_obstacle": with_obstacle,
                    "theta_goal": setup.theta_goal,
                    "states": result.states,
                    "actions": result.actions,
                }
            )
    stats = {
        "kept": len(rows),
        "with_obstacle": n_obs,
        "attempts": attempts,
        "rejected": {r: int(rejected[r]) for r in REJECT_REASONS},
        "lengths": [len(r["states"]) for r in rows],
    }
    return trajectories_table(rows), stats
