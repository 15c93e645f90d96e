"""The verified hybrid planner on a simulator setup (SPEC §11): its checker and the scene wiring.

:func:`neuroplan.planning.hybrid.plan_hybrid` knows neither the simulator nor the models; this
module gives it a checker for a :class:`~neuroplan.sim.Setup` loaded into a
:class:`~neuroplan.sim.Scene` (passed in; this module imports no pybullet).

**What a configuration must satisfy** (:func:`setup_validity`), in this order (cheapest first):

1. **joint limits** -- inside the URDF limits (``codec.THETA_LOWER`` / ``THETA_UPPER``);
2. **box** -- robot-box distance (PyBullet's, magnet included) greater than ``scene.clearance``
   (2 cm on the default profile), decided *tiered*: the collision spheres accept what is surely
   clear, reject what is surely too close, and PyBullet decides only the rest, so the verdicts are
   exactly PyBullet's. Near a start or goal that is itself closer than the clearance (but not in
   contact) the required distance narrows, as a funnel, to that end's own distance (less
   ``END_SLACK``), growing ``END_SLOPE`` m per rad of joint distance (max-norm) back to the
   clearance: the plan leaves the end, then keeps the clearance;
3. **table** -- every moving collision sphere above the table plane
   (``SphereChecker.table_validity``; the spheres hold the robot, so no table contact);
4. **self** -- no two non-adjacent links in contact (the scene's self-contact query: a sphere
   certificate, PyBullet where it cannot tell).

The cube is not checked (the goal configuration sits just above it by construction). An end that
fails 1, 3 or 4, or touches the box (distance <= 0), is ``invalid_start`` / ``invalid_goal``.
Setups without an obstacle skip step 2.

:func:`passing_proposals` asks the fast check of :meth:`HybridPlanner.solve` (does the proposal
pass as it is?) of a whole batch of queries in one pass, with the same verdicts.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass
from typing import TYPE_CHECKING, get_args

import numpy as np

from neuroplan.codec import THETA_LOWER, THETA_UPPER
from neuroplan.config import PlannerConfig, SceneConfig
from neuroplan.planner.densify import densify_many
from neuroplan.planner.pacing import SLOW_BAND, paced_waypoints
from neuroplan.planner.self_check import SelfContact
from neuroplan.planning.hybrid import CHECK_STEP, STEPS, HybridResult, HybridStatus, SolvedBy, plan_hybrid
from neuroplan.planning.rrt import plan_rrt_connect
from neuroplan.planning.smoothing import densify, shortcut, time_parameterise
from neuroplan.sim.collision_check import SphereChecker, ValidityBatch

if TYPE_CHECKING:  # no pybullet import at module level
    from neuroplan.sim import Scene, Setup

HYBRID_STATUSES: tuple[str, ...] = get_args(HybridStatus)  # every status a verified query ends with
SOLVED_BY: tuple[str, ...] = get_args(SolvedBy)  # the step that produced a solved query's path
CHECKER_MODE = "tiered"  # box verdicts exactly PyBullet's at the clearance (module docstring); in plan files
END_SLOPE = 0.15  # m per rad: how fast the required box distance grows back from an end inside the clearance
END_SLACK = 1e-4  # m: an end inside the clearance stays strictly valid under its own funnel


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
    """``plan(scene, setup, proposal, seed)`` with one sphere checker reused across setups."""

    def __init__(self, scene_cfg: SceneConfig, planner_cfg: PlannerConfig, budget: float) -> None:
        self.scene_cfg = scene_cfg
        self.planner_cfg = planner_cfg
        self.budget = budget
        self.checker = SphereChecker(scene_cfg, scene_cfg.clearance)
        self.self_contact = SelfContact(scene_cfg, self.checker)

    def validity(self, scene: Scene, setup: Setup) -> ValidityBatch:
        """:func:`setup_validity` for ``setup`` with this planner's checkers (loads it into ``scene``)."""
        return setup_validity(self.checker, self.self_contact, scene, setup)

    def checks(self, scene: Scene, setup: Setup) -> tuple[ValidityBatch, ValidityBatch]:
        """(search, full) validities for ``setup`` (loaded into ``scene``): ``full`` is
        :func:`setup_validity`; ``search`` leaves self contact out (lazy: the paths found with it
        are checked with ``full`` before they are returned)."""
        search = _search_validity(self.checker, scene, setup)
        return search, _with_self(search, self.self_contact, scene)

    def solve(
        self, scene: Scene, setup: Setup, proposal: np.ndarray, seed: int, fast: bool = False
    ) -> HybridResult:
        """``proposal`` (K, 7) θ waypoints between ``setup.theta0`` and ``setup.theta_goal``; the
        verified path (no time parameterisation). Every returned path passed the full check.

        ``fast``: first check start, proposal and goal densely in one call; when all of it passes,
        that polyline is the plan as it is (``ok_proposal``, not shortcut: the TM's own path).
        Otherwise, and without ``fast``, :func:`~neuroplan.planning.hybrid.plan_hybrid` (which
        also shortcuts a passing proposal), searching without self contact; its dense path is then
        checked for self contact, and only a path that touches itself is planned again with it.
        """
        t0 = time.perf_counter()
        search, full = self.checks(scene, setup)
        proposal = np.clip(np.asarray(proposal, dtype=np.float64).reshape(-1, 7), THETA_LOWER, THETA_UPPER)
        if fast and np.all(np.isfinite(proposal)):
            nodes = polyline(setup, proposal)
            dense = densify(nodes, CHECK_STEP)
            # Self contact only once the cheaper checks passed every row (else plan_hybrid repairs).
            if np.all(search(dense)) and not self.self_contact.contact(scene, dense).any():
                total = time.perf_counter() - t0
                times = {**dict.fromkeys(STEPS, 0.0), "check": total, "total": total}
                return HybridResult(nodes, dense, "ok_proposal", "proposal", times)
        res = self._hybrid(setup, proposal, search, seed, t0)
        if res.ok:
            t = time.perf_counter()
            touches = bool(self.self_contact.contact(scene, res.dense).any())
            res = with_time(res, "verify", time.perf_counter() - t)
            if touches:  # rare: plan again, self contact checked throughout
                res = self._hybrid(setup, proposal, full, seed, t0)
        return with_time(res, "check", time.perf_counter() - t0 - res.times["total"])

    def _hybrid(
        self, setup: Setup, proposal: np.ndarray, valid: ValidityBatch, seed: int, t0: float
    ) -> HybridResult:
        """:func:`plan_hybrid` with what is left of the budget since ``t0``."""
        left = self.budget - (time.perf_counter() - t0)
        return plan_hybrid(
            setup.theta0,
            setup.theta_goal,
            proposal,
            valid,
            self.planner_cfg,
            seed,
            THETA_LOWER,
            THETA_UPPER,
            left,
        )

    def plan(self, scene: Scene, setup: Setup, proposal: np.ndarray, seed: int) -> HybridPlan:
        """:meth:`solve` with its fast check first (the path :class:`~neuroplan.planner.Planner`
        returns for the query), time-parameterised for the executor: steps of ``scene_cfg.dq_max``,
        shorter near the box (:func:`~neuroplan.planner.pacing.paced_waypoints`)."""
        res = self.solve(scene, setup, proposal, seed, fast=True)
        return HybridPlan(self.schedule(setup, res.path) if res.ok else None, res)

    def schedule(self, setup: Setup, path: np.ndarray) -> np.ndarray:
        """Env-step targets (L, 7) that execute the verified ``path`` (K, 7) on ``setup``."""
        lower = None
        if setup.obstacle_xyz is not None:
            box_xyz, box_quat = setup.obstacle_xyz, setup.obstacle_quat

            def lower(thetas: np.ndarray) -> np.ndarray:
                return self.checker.bounds(thetas, box_xyz, box_quat)[0]

        near = self.scene_cfg.clearance + SLOW_BAND
        return paced_waypoints(path, self.scene_cfg.dq_max, lower, near)

    def close(self) -> None:
        self.checker.close()


def _box_validity(checker: SphereChecker, scene: Scene, setup: Setup) -> ValidityBatch:
    """Step 2 of the module docstring for ``setup`` (loaded into ``scene``), joint limits included."""
    if setup.obstacle_xyz is None:
        return checker.validity(None, None)
    clearance = scene.cfg.clearance
    ends = np.stack([setup.theta0, setup.theta_goal]).astype(np.float64)  # (2, 7)
    d_end = np.array([scene.obstacle_distance(q) for q in ends])  # (2,) PyBullet's
    if np.all(d_end > clearance):
        return checker.tiered_validity(setup.obstacle_xyz, setup.obstacle_quat, scene.clear_of_obstacle)
    funnel = np.minimum(d_end - END_SLACK, clearance)  # (2,) an end in contact keeps d <= 0: invalid
    box_xyz, box_quat = setup.obstacle_xyz, setup.obstacle_quat

    def is_valid_batch(thetas: np.ndarray) -> np.ndarray:
        thetas = np.atleast_2d(np.asarray(thetas, dtype=np.float64))
        far = np.abs(thetas[None] - ends[:, None]).max(axis=2)  # (2, N) rad
        need = np.clip((funnel[:, None] + END_SLOPE * far).min(axis=0), 0.0, clearance)  # (N,) m
        ok = np.all((thetas >= THETA_LOWER) & (thetas <= THETA_UPPER), axis=1)
        lower, upper = checker.bounds(thetas, box_xyz, box_quat)
        sure_ok, sure_bad = lower > need, upper <= need
        for i in np.flatnonzero(ok & ~sure_ok & ~sure_bad):
            sure_ok[i] = scene.obstacle_distance(thetas[i]) > need[i]
        return ok & sure_ok

    return is_valid_batch


def with_time(res: HybridResult, step: str, seconds: float) -> HybridResult:
    """``res`` with ``seconds`` more in ``step`` and in the total."""
    times = {**res.times, step: res.times.get(step, 0.0) + seconds, "total": res.times["total"] + seconds}
    return dataclasses.replace(res, times=times)


def _search_validity(checker: SphereChecker, scene: Scene, setup: Setup) -> ValidityBatch:
    """Joint limits, box and table for ``setup``, which this loads into ``scene``."""
    scene.load_setup(setup)
    box = _box_validity(checker, scene, setup)
    table = checker.table_validity()

    def is_valid_batch(thetas: np.ndarray) -> np.ndarray:
        thetas = np.atleast_2d(thetas)
        ok = box(thetas)
        if ok.any():
            ok[ok] = table(thetas[ok])
        return ok

    return is_valid_batch


def _with_self(valid: ValidityBatch, self_contact: SelfContact, scene: Scene) -> ValidityBatch:
    """``valid`` and no self contact, asked only of the rows ``valid`` passed."""

    def is_valid_batch(thetas: np.ndarray) -> np.ndarray:
        thetas = np.atleast_2d(thetas)
        ok = valid(thetas)
        if ok.any():
            ok[ok] = ~self_contact.contact(scene, thetas[ok])
        return ok

    return is_valid_batch


def setup_validity(
    checker: SphereChecker, self_contact: SelfContact, scene: Scene, setup: Setup
) -> ValidityBatch:
    """``is_valid_batch(thetas (N, 7)) -> (N,) bool`` for ``setup``, which this loads into ``scene``:
    joint limits, box, table and self contact (module docstring), each asked only of the rows that
    passed the cheaper ones."""
    return _with_self(_search_validity(checker, scene, setup), self_contact, scene)


def sphere_rrt_waypoints(
    planner: HybridPlanner, scene: Scene, setup: Setup, cfg: PlannerConfig, seed: int
) -> np.ndarray | None:
    """RRT-Connect + shortcut + time parameterisation on ``planner``'s checker
    (:func:`setup_validity`; edges checked in one batched call each, self contact lazily as in
    :meth:`HybridPlanner.solve`): (L, 7) waypoints, or None on a timeout. The expert's pipeline with
    the fast checker in place of PyBullet's per-state ``collision_free``."""
    search, full = planner.checks(scene, setup)
    path = _rrt_path(setup, search, cfg, seed)
    if path is not None and not np.all(full(densify(path, CHECK_STEP))):
        path = _rrt_path(setup, full, cfg, seed)  # rare: the path touches itself; search with it
    return None if path is None else time_parameterise(path, scene.cfg.dq_max)


def _rrt_path(setup: Setup, valid: ValidityBatch, cfg: PlannerConfig, seed: int) -> np.ndarray | None:
    """RRT-Connect + shortcut on ``valid``: (K, 7) or None."""

    def single(theta: np.ndarray) -> bool:
        return bool(valid(np.asarray(theta, dtype=np.float64)[None])[0])

    res = plan_rrt_connect(
        setup.theta0, setup.theta_goal, single, cfg, seed, THETA_LOWER, THETA_UPPER, is_valid_batch=valid
    )
    if res.path is None:
        return None
    rng = np.random.default_rng(seed)
    return shortcut(res.path, single, cfg.edge_resolution, cfg.shortcut_iterations, rng, valid)


# ------------------------------------------------------------------ the fast check, batched


def polyline(setup: Setup, proposal: np.ndarray) -> np.ndarray:
    """(K + 2, 7) start, ``proposal`` (K, 7) clipped to the joint limits, goal: what the fast check
    checks and what an ``ok_proposal`` plan returns."""
    inner = np.clip(np.asarray(proposal, dtype=np.float64).reshape(-1, 7), THETA_LOWER, THETA_UPPER)
    return np.vstack([setup.theta0, inner, setup.theta_goal])


def eligible(planner: HybridPlanner, scene: Scene, setups: list[Setup], proposals: np.ndarray) -> np.ndarray:
    """(N,) bool: finite proposals (N, K, 7) whose setup has no box or both ends farther than the
    clearance from it (the spheres' lower bound, one call for all ends; PyBullet's distance where
    the spheres cannot tell, as :func:`_box_validity` decides whether to use a funnel)."""
    ok = np.all(np.isfinite(proposals.reshape(len(setups), -1)), axis=1)
    boxed = [i for i, s in enumerate(setups) if s.has_obstacle and ok[i]]
    if boxed:
        ends = np.vstack([np.stack([setups[i].theta0, setups[i].theta_goal]) for i in boxed])  # (2B, 7)
        xyz = np.repeat(np.stack([setups[i].obstacle_xyz for i in boxed]), 2, axis=0)
        quat = np.repeat(np.stack([setups[i].obstacle_quat for i in boxed]), 2, axis=0)
        lower, _ = planner.checker.bounds(ends, xyz, quat)
        clearance = planner.scene_cfg.clearance
        sure = (lower.reshape(-1, 2) > clearance).all(axis=1)
        for i, s in zip(boxed, sure, strict=True):  # the spheres cannot tell: PyBullet's distances
            if not s:
                scene.load_setup(setups[i])
                ok[i] = all(
                    scene.obstacle_distance(q) > clearance for q in (setups[i].theta0, setups[i].theta_goal)
                )
    return ok


def passing_proposals(
    planner: HybridPlanner, scene: Scene, setups: list[Setup], proposals: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """``(passed (N,) bool, eligible (N,) bool)`` for ``proposals`` (N, K, 7) on ``setups``: the
    fast check of :meth:`HybridPlanner.solve` for N queries at once (a proposal passes when its
    whole dense polyline does). Query by query, most of that check's time is the numpy checker's
    per-call overhead, not the ~1 us a row of work; here

    1. **rows** -- each eligible query's :func:`polyline` is densified at ``CHECK_STEP`` exactly as
       the single check does (:func:`densify_many`), all rows stacked, each tagged with its query;
    2. **box** -- one sphere pass over all rows, each row against its own query's box: surely
       clear, surely too close, or undecided (the tiers of :meth:`SphereChecker.tiered_validity`, in
       the same float32); PyBullet decides the undecided rows with their query's setup loaded;
    3. **table**, then **self contact** on the rows still valid, one call each.

    ``passed[i]`` implies ``eligible[i]`` (:func:`eligible`); a query that is not eligible has not
    been checked. Loads setups into ``scene``."""
    n = len(setups)
    can = eligible(planner, scene, setups, proposals)
    queries = np.flatnonzero(can)
    passed = np.zeros(n, dtype=bool)
    if len(queries) == 0:
        return passed, can
    rows, counts = densify_many(np.stack([polyline(setups[i], proposals[i]) for i in queries]), CHECK_STEP)
    owner = np.repeat(queries, counts)  # (R,) query of each row
    valid = np.all((rows >= THETA_LOWER) & (rows <= THETA_UPPER), axis=1)
    valid &= _box(planner, scene, setups, rows, owner)
    if valid.any():
        valid[valid] = planner.checker.table_validity()(rows[valid])
    if valid.any():
        valid[valid] = ~planner.self_contact.contact(scene, rows[valid])
    bad = np.zeros(n, dtype=bool)
    bad[owner[~valid]] = True
    passed[queries] = ~bad[queries]
    return passed, can


def _box(
    planner: HybridPlanner, scene: Scene, setups: list[Setup], rows: np.ndarray, owner: np.ndarray
) -> np.ndarray:
    """(R,) bool: the box tier of each row against its own query's box (True where it has none)."""
    ok = np.ones(len(rows), dtype=bool)
    has = np.array([s.has_obstacle for s in setups], dtype=bool)  # (N,) per query, then per row
    idx = np.flatnonzero(has[owner])
    if len(idx) == 0:
        return ok
    xyz, quat = np.zeros((len(setups), 3)), np.tile([0.0, 0.0, 0.0, 1.0], (len(setups), 1))
    for q in np.flatnonzero(has):
        xyz[q], quat[q] = setups[q].obstacle_xyz, setups[q].obstacle_quat
    lower, upper = planner.checker.bounds(rows[idx], xyz[owner[idx]], quat[owner[idx]])
    # The sphere tiers in float32, as SphereChecker.tiered_validity compares them.
    margin = np.float32(planner.checker.margin)
    sure_ok = lower.astype(np.float32) > margin
    sure_bad = upper.astype(np.float32) <= margin
    ok[idx] = sure_ok
    undecided = idx[~sure_ok & ~sure_bad]
    for q in np.unique(owner[undecided]):
        scene.load_setup(setups[q])
        for r in undecided[owner[undecided] == q]:
            ok[r] = scene.clear_of_obstacle(rows[r])
    return ok


__all__ = [
    "CHECKER_MODE",
    "END_SLOPE",
    "HYBRID_STATUSES",
    "SOLVED_BY",
    "HybridPlan",
    "HybridPlanner",
    "eligible",
    "passing_proposals",
    "polyline",
    "setup_validity",
    "sphere_rrt_waypoints",
    "with_time",
]
