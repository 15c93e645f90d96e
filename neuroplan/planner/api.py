"""``neuroplan.Planner``: plan with a trained trajectory model from Python, on arrays.

Load once (the model, the scene it was trained in, the checker, a warm-up), then plan batches::

    planner = Planner.load("data/tm/TM5/final")       # a model folder or its model.pt
    plans = planner.plan(theta_start, goal_xyz, goal_quat, obstacle=(box_xyz, box_quat))
    plans[0].status, plans[0].path                    # "ok_proposal", (K, 7)

``neuroplan plan`` (:mod:`neuroplan.inference.batch`) is a file front end to this class. With
``verify=True`` every query's TM plan goes through the verified hybrid planner
(:mod:`neuroplan.planner.checker`: joint limits, box at the scene clearance, table, self
contact); see docs/PLANNING.md.

"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from neuroplan.codec import STATE, THETA_LOWER, THETA_UPPER, encode_state
from neuroplan.config import PlannerConfig, SceneConfig
from neuroplan.errors import ArtifactError, NeuroplanError
from neuroplan.names import CHECKPOINT

if TYPE_CHECKING:
    from neuroplan.models.tm import TrajectoryModel
    from neuroplan.planning.hybrid import HybridResult
    from neuroplan.sim import Scene, Setup

UNVERIFIED = "unverified"  # the status of a plan that was not verified (the TM's raw prediction)
Where = Callable[[int], str]  # query index -> its name in an error message


@dataclass(frozen=True)
class Plan:
    """One query's plan. With ``verify``: ``path`` runs from ``theta_start`` to ``theta_goal``
    inclusive (K >= 2 rows; the straight joint line between consecutive rows passed the dense
    check), or is None when ``status`` is a failure. Without: the TM's T-1 waypoints as predicted."""

    status: str  # checker.HYBRID_STATUSES, or UNVERIFIED
    path: np.ndarray | None  # (K, 7) rad
    ef_xyz: np.ndarray | None  # (K, 3) end-effector point of each row (m)
    mgt: np.ndarray | None  # (K,) magnet state, a probability in [0, 1]
    solved_by: str | None  # checker.SOLVED_BY when verified and solved
    theta_goal: np.ndarray  # (7,) the goal configuration used (given or by IK)
    times: dict[str, float] = field(default_factory=dict)  # s: "tm" (its share), hybrid steps, "total"
    # With verify, when solved: env-step targets that execute ``path`` (L, 7): steps of at most
    # scene.dq_max, shorter near the box (neuroplan.planner.pacing); None otherwise.
    waypoints: np.ndarray | None = None

    @property
    def ok(self) -> bool:
        return self.status == UNVERIFIED or self.status.startswith("ok")


def query_states(
    scene: Scene,
    theta_start: np.ndarray,
    goal_xyz: np.ndarray,
    goal_quat: np.ndarray,
    obs_xyz: np.ndarray,
    obs_quat: np.ndarray,
    theta_goal: np.ndarray,
    where: Where,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(s0 (N, 29), sT (N, 29), theta_goal (N, 7))`` of N queries (NaN rows of ``obs_*``: no
    obstacle; of ``theta_goal``: solve it by :func:`neuroplan.sim.sampling.goal_configuration`).

    ``s_0``: ``theta_start`` with its FK, magnet off. ``s_T``: :meth:`Scene.goal_state`. A given
    ``theta_goal`` must put the EE point within ``magnet_radius`` of the cube centre.
    """
    from neuroplan.sim import Setup
    from neuroplan.sim.sampling import goal_configuration

    n = len(theta_start)
    s0, sT, out_goal = np.empty((n, 29)), np.empty((n, 29)), np.empty((n, 7))
    radius = scene.cfg.magnet_radius
    for i in range(n):
        has_obs = not np.isnan(obs_xyz[i, 0])
        o_xyz, o_q = (obs_xyz[i], obs_quat[i]) if has_obs else (None, None)
        if not np.isnan(theta_goal[i, 0]):
            tg = theta_goal[i]
            dist = float(np.linalg.norm(scene.fk(tg)[0] - goal_xyz[i]))
            if dist > radius:
                raise ArtifactError(
                    f"{where(i)}: theta_goal puts the end effector {dist:.3f} m from the cube "
                    f"centre (more than magnet_radius {radius:g} m); fix it or leave it null to use IK"
                )
        else:
            tg = goal_configuration(scene, goal_xyz[i])
            if tg is None:
                raise ArtifactError(
                    f"{where(i)}: IK found no magnet-down configuration above goal_xyz "
                    f"{np.round(goal_xyz[i], 4).tolist()}; move the cube within reach or give theta_goal"
                )
        ef_xyz, ef_q = scene.fk(theta_start[i])
        s0[i] = encode_state(theta_start[i], 0.0, ef_xyz, ef_q, goal_xyz[i], goal_quat[i], o_xyz, o_q)
        sT[i] = scene.goal_state(Setup(theta_start[i], goal_xyz[i], goal_quat[i], o_xyz, o_q, tg))
        out_goal[i] = tg
    return s0, sT, out_goal


def _rows(x: object, width: int, n: int | None, name: str, nullable: bool = False) -> np.ndarray:
    """``x`` as (N, width) float64 (a single (width,) row broadcast to ``n`` rows); finite unless
    ``nullable`` (then NaN rows mean "absent"). One-line :class:`NeuroplanError` otherwise."""
    a = np.asarray(x, dtype=np.float64)
    if a.ndim == 1:
        a = a[None]
    if a.ndim != 2 or a.shape[1] != width or (n is not None and len(a) not in (1, n)):
        want = f"({width},) or ({'N' if n is None else n}, {width})"
        raise NeuroplanError(f"{name} has shape {np.shape(x)}, expected {want}")
    if n is not None and len(a) == 1 and n != 1:
        a = np.repeat(a, n, axis=0)
    absent = np.isnan(a).all(axis=1) if nullable else np.zeros(len(a), bool)
    if not np.all(np.isfinite(a[~absent])):
        raise NeuroplanError(f"{name} holds NaN/inf values; give finite numbers")
    return a.copy()


def _unit(q: np.ndarray, name: str) -> np.ndarray:
    """Rows of ``q`` (N, 4) scaled to unit norm (NaN rows stay NaN); a zero row is an error."""
    norm = np.linalg.norm(q, axis=1, keepdims=True)
    if np.any(norm == 0):
        raise NeuroplanError(f"{name} has a zero row; give unit quaternions xyzw")
    return q / norm


class Planner:
    """A loaded trajectory model in its scene, ready to plan batches of queries (module docstring).

    Holds one PyBullet scene (FK, goal IK, the checker's exact tier) and one sphere checker: use it
    as a context manager or call :meth:`close`. Not thread-safe.
    """

    def __init__(
        self,
        model: TrajectoryModel,
        scene_cfg: SceneConfig,
        planner_cfg: PlannerConfig | None = None,
        budget: float = 1.0,
        batch_size: int = 256,
        source: str = "<model>",
    ) -> None:
        from neuroplan.planner.checker import HybridPlanner
        from neuroplan.sim import Scene
        from neuroplan.sim.sphere_bounds import SphereBounds

        if isinstance(batch_size, bool) or not isinstance(batch_size, int) or batch_size < 1:
            raise NeuroplanError(f"batch size must be a positive integer, got {batch_size!r}")
        self.model, self.scene_cfg, self.batch_size, self.source = model.eval(), scene_cfg, batch_size, source
        self.planner_cfg = planner_cfg or PlannerConfig()
        self.budget = budget
        self.scene = Scene(scene_cfg)
        self.hybrid = HybridPlanner(scene_cfg, self.planner_cfg, budget)
        self.kinematics = SphereBounds(scene_cfg)  # compiled FK: PyBullet's EE point within ~2e-7 m

    @classmethod
    def load(
        cls,
        model: str | Path,
        scene: SceneConfig | None = None,
        planner: PlannerConfig | None = None,
        budget: float = 1.0,
        device: str | None = None,
        batch_size: int = 256,
        warm_up: bool = True,
    ) -> Planner:
        """Load the TM at ``model`` (a model folder or its ``model.pt``) in the scene its checkpoint
        records (``scene``, when given, must equal it; a checkpoint that records none needs it).
        ``planner``: RRT-Connect settings of the repair steps (default :class:`PlannerConfig`);
        ``budget``: seconds per verified query; ``device``: torch device of the TM (default CPU).
        ``warm_up``: plan one query now, so that the first real call is not the slow one."""
        from neuroplan.models.tm_inference import load_tm, tm_scene

        path = Path(model)
        path = path / CHECKPOINT if path.is_dir() else path
        scene_cfg = tm_scene(path, scene)
        tm = load_tm(path, device=device)
        planner_ = cls(tm, scene_cfg, planner, budget, batch_size, str(path))
        if warm_up:
            planner_.warm_up()
        return planner_

    def warm_up(self) -> None:
        """Plan one fixed query with a box beside the arm (compiles the kernels, primes torch)."""
        start = np.array([0.0, 0.3, 0.0, -1.5, 0.0, 1.2, 0.0])
        box = (np.array([0.5, 0.4, 0.3]), np.array([0.0, 0.0, 0.0, 1.0]))
        self.plan(start, np.array([0.55, 0.0, 0.025]), np.array([0.0, 0.0, 0.0, 1.0]), box)

    def plan(
        self,
        theta_start: np.ndarray,
        goal_xyz: np.ndarray,
        goal_quat: np.ndarray,
        obstacle: tuple[np.ndarray, np.ndarray] | None = None,
        *,
        theta_goal: np.ndarray | None = None,
        verify: bool = True,
        seed: int = 0,
        where: Where | None = None,
    ) -> list[Plan] | Plan:
        """Plan N queries: ``theta_start`` (N, 7) rad, ``goal_xyz`` (N, 3) m cube centres,
        ``goal_quat`` (N, 4) xyzw; ``obstacle`` None (no box) or ``(xyz (N, 3), quat (N, 4))`` (a
        NaN row: no box for that query); ``theta_goal`` (N, 7) or None (IK; NaN rows too).
        A single (7,) query gives one :class:`Plan`, a batch a list. Query i's RRT-Connect seed is
        ``seed + i``. ``where(i)`` names query i in error messages (default "query i")."""
        single = np.ndim(theta_start) == 1
        start = _rows(theta_start, 7, None, "theta_start")
        n = len(start)
        goal_xyz, goal_quat = (
            _rows(goal_xyz, 3, n, "goal_xyz"),
            _unit(_rows(goal_quat, 4, n, "goal_quat"), "goal_quat"),
        )
        nan3, nan4 = np.full((n, 3), np.nan), np.full((n, 4), np.nan)
        obs_xyz, obs_quat = (nan3, nan4) if obstacle is None else obstacle
        obs_xyz, obs_quat = (
            _rows(obs_xyz, 3, n, "obstacle xyz", True),
            _rows(obs_quat, 4, n, "obstacle quat", True),
        )
        if not np.array_equal(np.isnan(obs_xyz[:, 0]), np.isnan(obs_quat[:, 0])):
            raise NeuroplanError("obstacle xyz and quat must both be NaN (no box) in the same rows")
        obs_quat = _unit(obs_quat, "obstacle quat")
        goal = np.full((n, 7), np.nan) if theta_goal is None else _rows(theta_goal, 7, n, "theta_goal", True)
        for name, theta in (("theta_start", start), ("theta_goal", goal)):
            with np.errstate(invalid="ignore"):
                bad = np.argwhere((theta < THETA_LOWER) | (theta > THETA_UPPER))
            if len(bad):
                i, j = (int(k) for k in bad[0])
                raise NeuroplanError(
                    f"{(where or _default_where)(i)}: {name}[{j}] = {theta[i, j]:.6g} rad is outside the "
                    f"joint limits [{THETA_LOWER[j]:.4g}, {THETA_UPPER[j]:.4g}]"
                )
        plans = self._plan(start, goal_xyz, goal_quat, obs_xyz, obs_quat, goal, verify, seed, where)
        return plans[0] if single else plans

    def _plan(
        self,
        start: np.ndarray,
        goal_xyz: np.ndarray,
        goal_quat: np.ndarray,
        obs_xyz: np.ndarray,
        obs_quat: np.ndarray,
        goal: np.ndarray,
        verify: bool,
        seed: int,
        where: Where | None,
    ) -> list[Plan]:
        """Validated (N, ...) arrays -> N plans: FK/IK, the TM in batches, then each verified."""
        t0 = time.perf_counter()
        s0, sT, goal = query_states(
            self.scene, start, goal_xyz, goal_quat, obs_xyz, obs_quat, goal, where or _default_where
        )
        n = len(start)
        pred = np.empty((n, self.model.n_timesteps, 29))
        for k in range(0, n, self.batch_size):
            rows = slice(k, k + self.batch_size)
            pred[rows] = self._predict(s0[rows], sT[rows])
        if not np.all(np.isfinite(pred)):
            raise ArtifactError(
                f"{self.source}: the model produced non-finite plans; the checkpoint is broken"
            )
        share = (time.perf_counter() - t0) / max(n, 1)  # FK/IK and TM time per query
        th, ef, mg = STATE["theta"].slice, STATE["ef_xyz"].slice, STATE["mgt"].start
        if not verify:
            return [
                Plan(
                    UNVERIFIED,
                    pred[i, :, th],
                    pred[i, :, ef],
                    pred[i, :, mg],
                    None,
                    goal[i],
                    {"tm": share, "total": share},
                )
                for i in range(n)
            ]
        ends = (start, goal_xyz, goal_quat, obs_xyz, obs_quat, goal)
        setups = [_setup(*(e[i] for e in ends)) for i in range(n)]
        return self._verified(setups, pred[:, :, th], seed, share)

    def _predict(self, s0: np.ndarray, sT: np.ndarray) -> np.ndarray:
        """(B, T-1, 29) states for queries ``s0``, ``sT`` (B, 29): what
        :func:`~neuroplan.models.tm_inference.plan` returns, without its switch to eval mode and
        back on every call (it walks every module, ~0.4 ms a query; this model stays in eval mode)."""
        import torch

        ref = self.model.in_norm.mean
        with torch.no_grad():
            s0_t, sT_t = (torch.as_tensor(x, dtype=ref.dtype, device=ref.device) for x in (s0, sT))
            return self.model.predict_states(s0_t, sT_t).cpu().numpy().astype(np.float64)

    def _verified(self, setups: list[Setup], proposals: np.ndarray, seed: int, share: float) -> list[Plan]:
        """N queries through the hybrid planner: ``proposals`` (N, T-1, 7). All proposals are
        checked in one pass first (:func:`~neuroplan.planner.checker.passing_proposals`); each that
        does not pass is then solved on its own (repair, RRT-Connect, smoothing), with the verdicts
        and seeds :meth:`HybridPlanner.solve` gives it alone."""
        from neuroplan.planner.checker import passing_proposals, polyline, with_time
        from neuroplan.planning.hybrid import STEPS, HybridResult

        t = time.perf_counter()
        passed, checked = passing_proposals(self.hybrid, self.scene, setups, proposals)
        check = (time.perf_counter() - t) / max(len(setups), 1)  # the batch check's share per query
        plans = []
        for i, setup in enumerate(setups):
            if passed[i]:
                times = {**dict.fromkeys(STEPS, 0.0), "check": check, "total": check}
                res = HybridResult(polyline(setup, proposals[i]), None, "ok_proposal", "proposal", times)
            else:  # a query the batch already failed skips solve's own fast check
                res = self.hybrid.solve(self.scene, setup, proposals[i], seed + i, fast=not checked[i])
                res = with_time(res, "check", check)
            plans.append(self._plan_of(res, setup, share))
        return plans

    def _plan_of(self, res: HybridResult, setup: Setup, share: float) -> Plan:
        """The :class:`Plan` of one hybrid result (``share``: this query's FK/IK and TM seconds)."""
        from neuroplan.planner.checker import with_time

        goal = setup.theta_goal
        if not res.ok:
            times = {"tm": share, **res.times, "total": share + res.times["total"]}
            return Plan(res.status, None, None, None, None, goal, times)
        t = time.perf_counter()
        waypoints = self.hybrid.schedule(setup, res.path)
        res = with_time(res, "schedule", time.perf_counter() - t)
        times = {"tm": share, **res.times, "total": share + res.times["total"]}
        ef = np.stack([self.kinematics.ee_frame(q)[:3, 3] for q in res.path])  # (K, 3)
        mgt = np.zeros(len(res.path))
        mgt[-1] = 1.0  # the magnet switches on at the goal
        return Plan(res.status, res.path, ef, mgt, res.solved_by, goal, times, waypoints)

    def close(self) -> None:
        self.hybrid.close()
        self.scene.close()

    def __enter__(self) -> Planner:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _setup(*query: np.ndarray) -> Setup:
    """One query's rows (start, goal_xyz, goal_quat, box xyz, box quat, theta_goal) as a
    :class:`~neuroplan.sim.Setup` (a NaN box row: no obstacle)."""
    from neuroplan.sim import Setup

    start, goal_xyz, goal_quat, o_xyz, o_q, goal = query
    has_obs = not np.isnan(o_xyz[0])
    return Setup(start, goal_xyz, goal_quat, o_xyz if has_obs else None, o_q if has_obs else None, goal)


def _default_where(i: int) -> str:
    return f"query {i}"


__all__ = ["UNVERIFIED", "Plan", "Planner", "query_states"]
