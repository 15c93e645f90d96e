"""Execute a planned trajectory in the simulator and record one :class:`Episode` (SPEC §7.3).

Protocol per waypoint (both modes):

* **cfg** -- ``waypoints`` are joint configurations (T, 7); the target is the waypoint itself.
* **ee_ik** -- ``waypoints`` are end-effector points (T, 3); the target is
  ``scene.ik(xyz, quat, seed_theta=current theta, tol=cfg.ik_tol)``. ``quats`` (T, 4) optionally
  constrains the IK orientation (default: position-only IK, the least restrictive choice).
  **IK failure**: the waypoint is recorded as ``ik_failed`` and *not reached*, no env step is
  spent on it (``repeats = 0``) and execution continues with the next waypoint from where the
  robot stands; such waypoints are excluded from r, s_bar, alpha_bar and d_exec but count in w%.

The command ``scene.step_toward(target)`` is repeated (at least once, at most ``cfg.max_repeats``
env steps) until the waypoint is reached: cfg mode ``max|theta - target| < cfg.tol_cfg``, ee_ik
mode ``|ee - xyz| < cfg.tol_ee``. After the last waypoint one extra env step with ``dmgt = +1``
switches the magnet on (toward the last target, or holding still if there was none).

``d_goal`` is measured from the final end-effector point to the goal cube's *set-up* centre
(``setup.goal_xyz``), the task target, so an attached cube does not trivially give ~0.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields
from typing import TYPE_CHECKING, Any, Literal

import numpy as np

from neuroplan.codec import STATE
from neuroplan.config import EvalConfig
from neuroplan.names import MODES

if TYPE_CHECKING:  # keeps this module (and sim_metrics) free of a pybullet import
    from neuroplan.sim import Scene, Setup

Mode = Literal["cfg", "ee_ik"]
_THETA = STATE["theta"].slice
_EF = STATE["ef_xyz"].slice


@dataclass
class Episode:
    """Per-episode record of one simulator execution (T waypoints)."""

    mode: str  # "cfg" | "ee_ik"
    reached: np.ndarray  # (T,) bool, waypoint reached within max_repeats
    repeats: np.ndarray  # (T,) int, env steps spent on the waypoint (0 where IK failed)
    ik_failed: np.ndarray  # (T,) bool (always False in cfg mode)
    collided_wp: np.ndarray  # (T,) bool, robot-obstacle contact while executing the waypoint
    predicted_xyz: np.ndarray  # (T, 3) planned EE waypoint (m)
    executed_xyz: np.ndarray  # (T, 3) EE after the waypoint's steps (m); NaN where IK failed
    final_xyz: np.ndarray  # (3,) EE after the magnet step (m)
    goal_xyz: np.ndarray  # (3,) goal cube centre of the setup (m)
    collided: bool  # any robot-obstacle contact in any env step, magnet step included
    table_contact: bool  # any table contact
    self_collision: bool  # any self-collision
    attached: bool  # cube attached to the magnet at the end
    steps: int  # env steps executed, magnet step included
    meta: dict[str, Any] = field(default_factory=dict)  # caller's tags (model, setup_id, ...)

    @property
    def n_waypoints(self) -> int:
        return len(self.reached)

    @property
    def executed(self) -> np.ndarray:
        """(T,) bool: waypoints that were commanded (IK succeeded or cfg mode)."""
        return ~self.ik_failed

    @property
    def d_goal(self) -> float:
        return float(np.linalg.norm(self.final_xyz - self.goal_xyz))

    @property
    def success(self) -> bool:
        return self.attached and not self.collided

    def to_row(self) -> dict[str, Any]:
        """Flat dict for a Parquet row: scalars, plus lists of floats/bools (xyz arrays as (T*3,) lists)."""
        row: dict[str, Any] = dict(self.meta)
        for f in fields(self):
            if f.name == "meta":
                continue
            v = getattr(self, f.name)
            row[f.name] = v.reshape(-1).tolist() if isinstance(v, np.ndarray) else v
        row["n_waypoints"] = self.n_waypoints
        row["d_goal"] = self.d_goal
        row["success"] = self.success
        return row

    @classmethod
    def from_row(cls, row: dict[str, Any]) -> Episode:
        """Inverse of :meth:`to_row` (extra keys go to ``meta``)."""

        def arr(key: str, dtype: type, width: int | None = None) -> np.ndarray:
            a = np.asarray(list(row[key]), dtype=dtype)
            return a.reshape(-1, width) if width else a

        own = {f.name for f in fields(cls)} | {"n_waypoints", "d_goal", "success"}
        return cls(
            mode=str(row["mode"]),
            reached=arr("reached", bool),
            repeats=arr("repeats", np.int64),
            ik_failed=arr("ik_failed", bool),
            collided_wp=arr("collided_wp", bool),
            predicted_xyz=arr("predicted_xyz", np.float64, 3),
            executed_xyz=arr("executed_xyz", np.float64, 3),
            final_xyz=arr("final_xyz", np.float64),
            goal_xyz=arr("goal_xyz", np.float64),
            collided=bool(row["collided"]),
            table_contact=bool(row["table_contact"]),
            self_collision=bool(row["self_collision"]),
            attached=bool(row["attached"]),
            steps=int(row["steps"]),
            meta={k: v for k, v in row.items() if k not in own},
        )


def _check_waypoints(waypoints: np.ndarray, mode: str) -> np.ndarray:
    if mode not in MODES:
        raise ValueError(f"execute: mode must be one of {', '.join(MODES)}, got {mode!r}")
    w = np.asarray(waypoints, dtype=np.float64)
    width = 7 if mode == "cfg" else 3
    if w.ndim != 2 or w.shape[1] != width or len(w) == 0:
        raise ValueError(f"execute: {mode} mode needs waypoints of shape (T, {width}), got {w.shape}")
    if not np.all(np.isfinite(w)):
        raise ValueError("execute: waypoints contain NaN/inf")
    return w


def execute(
    scene: Scene,
    setup: Setup,
    waypoints: np.ndarray,
    mode: Mode,
    cfg: EvalConfig,
    *,
    quats: np.ndarray | None = None,
    predicted_xyz: np.ndarray | None = None,
    meta: dict[str, Any] | None = None,
) -> Episode:
    """Load ``setup`` into ``scene``, follow ``waypoints`` and record an :class:`Episode`.

    ``waypoints``: (T, 7) joint configurations (``mode="cfg"``) or (T, 3) EE points (``"ee_ik"``).
    ``quats``: optional (T, 4) xyzw IK orientations (ee_ik only). ``predicted_xyz``: (T, 3) planned EE
    waypoints for d_exec; default FK of the configurations (cfg) or the EE waypoints themselves
    (ee_ik). A model that predicts its own ``ef_xyz`` head should pass it here.
    """
    w = _check_waypoints(waypoints, mode)
    T = len(w)
    if quats is not None:
        quats = np.asarray(quats, dtype=np.float64)
        if mode != "ee_ik" or quats.shape != (T, 4):
            raise ValueError(f"execute: quats must be (T, 4) = ({T}, 4) and only in ee_ik mode")
    if predicted_xyz is None:
        # FK before load_setup is fine: fk leaves the sim as it was, and only the robot matters.
        predicted_xyz = np.stack([scene.fk(q)[0] for q in w]) if mode == "cfg" else w.copy()
    predicted_xyz = np.asarray(predicted_xyz, dtype=np.float64)
    if predicted_xyz.shape != (T, 3):
        raise ValueError(f"execute: predicted_xyz must be ({T}, 3), got {predicted_xyz.shape}")

    state = scene.load_setup(setup)
    reached = np.zeros(T, dtype=bool)
    repeats = np.zeros(T, dtype=np.int64)
    ik_failed = np.zeros(T, dtype=bool)
    collided_wp = np.zeros(T, dtype=bool)
    executed_xyz = np.full((T, 3), np.nan)
    table_contact = self_collision = False
    steps = 0
    target: np.ndarray | None = None

    for t in range(T):
        if mode == "cfg":
            target = w[t]
        else:
            sol = scene.ik(
                w[t], None if quats is None else quats[t], seed_theta=state[_THETA], tol=cfg.ik_tol
            )
            if sol is None:
                ik_failed[t] = True
                continue
            target = np.asarray(sol, dtype=np.float64)
        for _ in range(cfg.max_repeats):
            res = scene.step_toward(target)
            state = res.state
            steps += 1
            repeats[t] += 1
            collided_wp[t] |= bool(res.collided)
            table_contact |= bool(res.table_contact)
            self_collision |= bool(res.self_collision)
            if mode == "cfg":
                done = float(np.max(np.abs(state[_THETA] - target))) < cfg.tol_cfg
            else:
                done = float(np.linalg.norm(state[_EF] - w[t])) < cfg.tol_ee
            if done:
                reached[t] = True
                break
        executed_xyz[t] = state[_EF]

    # Magnet on at the last waypoint: one extra env step toward the last target (or hold still).
    hold = target if target is not None else state[_THETA].copy()
    res = scene.step_toward(hold, dmgt=1)
    state = res.state
    steps += 1
    magnet_collided = bool(res.collided)
    table_contact |= bool(res.table_contact)
    self_collision |= bool(res.self_collision)

    return Episode(
        mode=mode,
        reached=reached,
        repeats=repeats,
        ik_failed=ik_failed,
        collided_wp=collided_wp,
        predicted_xyz=predicted_xyz,
        executed_xyz=executed_xyz,
        final_xyz=np.asarray(state[_EF], dtype=np.float64).copy(),
        goal_xyz=np.asarray(setup.goal_xyz, dtype=np.float64).copy(),
        collided=bool(collided_wp.any() or magnet_collided),
        table_contact=table_contact,
        self_collision=self_collision,
        attached=bool(scene.attached),
        steps=steps,
        meta=dict(meta or {}),
    )
