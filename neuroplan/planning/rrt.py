"""RRT-Connect in joint space through OMPL's Python bindings (``ompl`` 2.x, nanobind).

The planner sees the robot only through a validity callable ``is_valid(theta (7,)) -> bool`` so
that it stays free of pybullet; the caller passes e.g. ``scene.collision_free``.

Determinism: OMPL draws every RNG seed from one process-wide seed generator. ``RNG.setSeed``
resets that generator, so calling it right before the state space / sampler / planner are
created makes one call's samples a pure function of the seed, even after earlier planning in
the same process (OMPL then logs "Random number generation already started" -- a warning about
RNGs created *before*, which we do not use; we silence it). OMPL ignores seed 0, hence the seed
is mapped to a non-zero 32-bit value. Not thread-safe: concurrent OMPL planning in one process
would share the generator (use processes, as the data generator does).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal

import numpy as np

from neuroplan.config import PlannerConfig

# "exhausted": cfg.max_iterations spent (reproducible); "timeout": the cfg.timeout clock ran out first
# (depends on the machine's speed -- a safety net, not the intended limit).
PlanStatus = Literal["ok", "exhausted", "timeout", "invalid_start", "invalid_goal"]
N_JOINTS = 7
BatchValidity = Callable[[np.ndarray], np.ndarray]  # thetas (N, 7) -> (N,) bool


@dataclass(frozen=True)
class PlanResult:
    """Outcome of one planning query."""

    path: np.ndarray | None  # (K, 7) waypoints incl. start and goal; None unless status == "ok"
    status: PlanStatus
    time_s: float  # wall time of the whole query (setup + solve), seconds
    iterations: int = 0  # RRT-Connect iterations the search ran

    @property
    def ok(self) -> bool:
        return self.status == "ok"


def ompl_seed(seed: int) -> int:
    """Map any non-negative ``seed`` to the non-zero 32-bit seed OMPL accepts (0 is ignored by OMPL)."""
    state = np.random.SeedSequence(int(seed)).generate_state(1, dtype=np.uint32)[0]
    return int(state) or 1


def _seed_ompl(seed: int) -> None:
    """Reset OMPL's global seed generator without its "already started" log noise."""
    from ompl import util as ou

    previous = ou.getLogLevel()
    ou.setLogLevel(ou.LogLevel.LOG_NONE)
    try:
        ou.RNG.setSeed(ompl_seed(seed))
    finally:
        ou.setLogLevel(previous)


def _check_inputs(start: np.ndarray, goal: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> None:
    for name, arr in (("start", start), ("goal", goal), ("lower", lower), ("upper", upper)):
        if arr.shape != (N_JOINTS,) or not np.all(np.isfinite(arr)):
            raise ValueError(
                f"plan_rrt_connect: {name} must be a finite ({N_JOINTS},) array, got shape {arr.shape}"
            )
    if np.any(upper <= lower):
        raise ValueError("plan_rrt_connect: every upper joint bound must exceed its lower bound")


def _in_bounds(theta: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> bool:
    return bool(np.all(theta >= lower) and np.all(theta <= upper))


def _batch_motion_validator(
    si: object, is_valid_batch: BatchValidity, resolution: float, errors: list[BaseException]
) -> object:
    """An OMPL motion validator checking an edge's samples in one ``is_valid_batch`` call.

    Same samples as OMPL's discrete validator: ``n = ceil(|b - a| / resolution)`` even steps,
    ``a`` excluded (a tree state, already valid) and ``b`` included.
    """
    from ompl import base as ob

    class BatchMotionValidator(ob.MotionValidator):
        def checkMotion(self, s1: object, s2: object, *last_valid: object) -> bool:
            if errors or last_valid:  # the lastValid overload is not used by RRT-Connect
                return False
            try:
                a = np.fromiter((s1[j] for j in range(N_JOINTS)), dtype=np.float64, count=N_JOINTS)
                b = np.fromiter((s2[j] for j in range(N_JOINTS)), dtype=np.float64, count=N_JOINTS)
                n = max(1, int(np.ceil(np.linalg.norm(b - a) / resolution)))
                steps = a + (b - a) * (np.arange(1, n + 1, dtype=np.float64)[:, None] / n)  # (n, 7)
                steps[-1] = b
                return bool(np.all(is_valid_batch(steps)))
            except BaseException as exc:
                errors.append(exc)
                return False

    return BatchMotionValidator(si)


class _IterationBudget:
    """OMPL termination callable: true once it has been asked ``limit`` times.

    RRT-Connect asks its termination condition once per iteration of its main loop, so the count
    is the iteration count -- a limit that, unlike a clock, gives the same answer on every machine.
    """

    def __init__(self, limit: int) -> None:
        self.limit = limit
        self.count = 0

    @property
    def spent(self) -> bool:
        return self.count >= self.limit

    def __call__(self) -> bool:
        if self.count >= self.limit:
            return True
        self.count += 1
        return False


def plan_rrt_connect(
    start: np.ndarray,
    goal: np.ndarray,
    is_valid: Callable[[np.ndarray], bool],
    cfg: PlannerConfig,
    seed: int,
    lower: np.ndarray,
    upper: np.ndarray,
    *,
    is_valid_batch: BatchValidity | None = None,
) -> PlanResult:
    """Plan a collision-free joint-space path from ``start`` (7,) to ``goal`` (7,).

    Edges are validated by OMPL's discrete motion validator every ``cfg.edge_resolution`` rad of
    joint-space (Euclidean) distance -- or, given ``is_valid_batch``, by one batched call per edge
    on the same samples (:func:`_batch_motion_validator`); single states still go through
    ``is_valid``. The tree extension step is ``cfg.range`` rad. The search stops at the first
    connection, after ``cfg.max_iterations`` iterations ("exhausted") or after ``cfg.timeout`` s
    ("timeout"), whichever comes first. The iteration bound makes the outcome a pure function of
    the inputs and the seed on any machine; the clock is only a safety net. The returned path is
    OMPL's raw RRT-Connect path (smooth it with :func:`neuroplan.planning.smoothing.shortcut`).
    """
    from ompl import base as ob
    from ompl import geometric as og
    from ompl import util as ou

    t0 = time.perf_counter()
    start = np.asarray(start, dtype=np.float64)
    goal = np.asarray(goal, dtype=np.float64)
    lower = np.asarray(lower, dtype=np.float64)
    upper = np.asarray(upper, dtype=np.float64)
    _check_inputs(start, goal, lower, upper)
    # OMPL would report these as a generic failure; a caller wants to know which end is bad.
    if not _in_bounds(start, lower, upper) or not is_valid(start):
        return PlanResult(None, "invalid_start", time.perf_counter() - t0)
    if not _in_bounds(goal, lower, upper) or not is_valid(goal):
        return PlanResult(None, "invalid_goal", time.perf_counter() - t0)

    previous_level = ou.getLogLevel()
    ou.setLogLevel(ou.LogLevel.LOG_WARN)  # OMPL prints an INFO line per solve otherwise
    try:
        _seed_ompl(seed)  # before anything that owns an RNG (sampler, nearest-neighbour struct)
        space = ob.RealVectorStateSpace(N_JOINTS)
        bounds = ob.RealVectorBounds(N_JOINTS)
        for j in range(N_JOINTS):
            bounds.setLow(j, float(lower[j]))
            bounds.setHigh(j, float(upper[j]))
        space.setBounds(bounds)
        si = ob.SpaceInformation(space)

        # Exceptions must not cross into C++; remember the first and re-raise after solve.
        errors: list[BaseException] = []

        def _checker(state: object) -> bool:
            if errors:
                return False
            try:
                theta = np.fromiter((state[j] for j in range(N_JOINTS)), dtype=np.float64, count=N_JOINTS)
                return bool(is_valid(theta))
            except BaseException as exc:
                errors.append(exc)
                return False

        si.setStateValidityChecker(_checker)
        # OMPL's resolution is a fraction of the space's maximum extent (the bounds' diagonal).
        si.setStateValidityCheckingResolution(min(1.0, cfg.edge_resolution / si.getMaximumExtent()))
        if is_valid_batch is not None:
            validator = _batch_motion_validator(si, is_valid_batch, cfg.edge_resolution, errors)
            si.setMotionValidator(validator)
        si.setup()

        s_start, s_goal = si.allocState(), si.allocState()
        for j in range(N_JOINTS):
            s_start[j] = float(start[j])
            s_goal[j] = float(goal[j])
        pdef = ob.ProblemDefinition(si)
        pdef.setStartAndGoalStates(s_start, s_goal)
        planner = og.RRTConnect(si)
        planner.setRange(cfg.range)
        planner.setProblemDefinition(pdef)
        planner.setup()
        iterations = _IterationBudget(cfg.max_iterations)
        ptc = ob.plannerOrTerminationCondition(
            ob.PlannerTerminationCondition(iterations), ob.timedPlannerTerminationCondition(cfg.timeout)
        )
        status = planner.solve(ptc)
        if errors:
            raise errors[0]
        exact = status == ob.PlannerStatus.EXACT_SOLUTION and pdef.hasExactSolution()
        if not exact:
            why = "exhausted" if iterations.spent else "timeout"
            return PlanResult(None, why, time.perf_counter() - t0, iterations.count)
        sol = pdef.getSolutionPath()
        path = np.array(
            [[sol.getState(k)[j] for j in range(N_JOINTS)] for k in range(sol.getStateCount())],
            dtype=np.float64,
        )  # (K, 7)
    finally:
        ou.setLogLevel(previous_level)
    # OMPL copies the endpoints; pin them bit-exactly so callers can test path[0] == start.
    path[0], path[-1] = start, goal
    return PlanResult(path, "ok", time.perf_counter() - t0, iterations.count)
