"""Does the self-supervised signal see the box? Two measurements of the frozen FM (issue 10).

Rectification can only teach a trajectory model to avoid the obstacle if the FM *stops* the arm
where the box is. Two views of that:

* **Blocked joints** (:func:`blocked_joint_errors`, on the FM/IM test set). In a colliding
  transition some joints realise much less than their command: joint j of row i is *blocked* when
  ``|a_cmd| >= MOVING · dq_max`` and ``a_real / a_cmd < BLOCKED_RATIO`` (``a_cmd`` the commanded
  step clipped to ``±dq_max``). The FM's θ error on those entries is set beside the *naive* error
  ``|θ + a_cmd − θ'|``, the error of a model that ignores the box. ``explained`` =
  ``1 − fm / naive``: 0 means the FM does not stop the arm at all, 1 means it stops it exactly.
* **Straight lines through the box** (:func:`line_signal`, on obstacle setups of the TM test set).
  The joint-space line from start to goal (T+1 states, states from the simulator's FK) is executed
  in Cfg mode; where it collides it is a path *through* the box, and the setup's expert trajectory
  (collision-free, executed) one *beside* it. Per path the collision head's score is the maximum
  over its steps of ``sigmoid(collision_logit(s_t, Δθ_t))``. The rectified line (the target the TM
  is trained towards) is compared with what the simulator did: the mean EE distance of the
  rectified and of the executed waypoints from the line's own waypoints.
"""

from __future__ import annotations

import numpy as np
import torch
from torch import nn

from neuroplan.codec import ACTION, STATE
from neuroplan.config import EvalConfig, SceneConfig
from neuroplan.data.tables import Trajectories, Transitions
from neuroplan.evaluation.execution import execute
from neuroplan.planning.interpolation import interpolate
from neuroplan.sim.scene import Scene, Setup
from neuroplan.training.rectification import rectify

BLOCKED_RATIO = 0.5  # a joint realising less than half its commanded step is blocked
FREE_RATIO = 0.8  # ... and one realising at least 80 % of it moved freely
MOVING = 0.25  # only joints commanded at least a quarter of dq_max are judged
_MGT_OFF_LOGIT = -20.0  # a line's intermediate states have the magnet off (logit of ~0)
_TH, _MGT = STATE["theta"].slice, STATE["mgt"].slice
_EF, _EF_R = STATE["ef_xyz"].slice, STATE["ef_R"].slice


def _summary(fm_err: np.ndarray, naive_err: np.ndarray) -> dict[str, float]:
    n = int(fm_err.size)
    fm_mae = float(fm_err.mean()) if n else float("nan")
    naive_mae = float(naive_err.mean()) if n else float("nan")
    explained = 1.0 - fm_mae / naive_mae if naive_mae > 0 else float("nan")  # NaN > 0 is False too
    return {"n": n, "fm_mae": fm_mae, "naive_mae": naive_mae, "explained": explained}


@torch.no_grad()
def blocked_joint_errors(fm: nn.Module, test: Transitions, dq_max: float) -> dict[str, dict[str, float]]:
    """FM θ error (rad) on blocked joints, on freely moving joints of colliding rows, and on
    non-colliding rows, each beside the naive error; plus the collision head's mean probability."""
    fm = fm.cpu().eval()
    s, a = torch.as_tensor(test.s).float(), torch.as_tensor(test.a).float()
    pred = fm.predict_state(s, a).double().numpy()  # (N, 29)
    cmd = np.clip(test.a[:, ACTION["dtheta"].slice], -dq_max, dq_max)  # (N, 7)
    theta, theta_next = test.s[:, _TH], test.s_next[:, _TH]
    fm_err, naive_err = np.abs(pred[:, _TH] - theta_next), np.abs(theta + cmd - theta_next)
    moving = np.abs(cmd) >= MOVING * dq_max
    ratio = np.divide(test.a_real, cmd, out=np.ones_like(cmd), where=moving)
    col = np.asarray(test.collided)[:, None]
    masks = {
        "blocked": col & moving & (ratio < BLOCKED_RATIO),
        "free_in_colliding": col & moving & (ratio >= FREE_RATIO),
        "non_colliding": ~col & moving,
    }
    out = {name: _summary(fm_err[m], naive_err[m]) for name, m in masks.items()}
    p = torch.sigmoid(fm.collision_logit(s, a)).double().numpy() if hasattr(fm, "collision_logit") else None
    if p is not None:
        out["collision_p"] = {
            "collided": float(p[col[:, 0]].mean()),
            "not_collided": float(p[~col[:, 0]].mean()),
        }
    return out


def _collision_score(fm: nn.Module, states: np.ndarray) -> float:
    """Max over steps of the collision probability along ``states`` (L, 29), magnet unchanged."""
    s = torch.as_tensor(states).float()
    dtheta = s[1:, _TH] - s[:-1, _TH]  # (L-1, 7)
    action = torch.cat([dtheta, torch.zeros_like(dtheta[:, :1])], dim=1)  # (L-1, 8)
    return float(torch.sigmoid(fm.collision_logit(s[:-1], action)).max())


def _line_states(scene: Scene, s0: np.ndarray, thetas: np.ndarray) -> np.ndarray:
    """(T+1, 29) states along the joint path ``thetas`` (T+1, 7): FK by the simulator, scene fixed."""
    out = np.repeat(s0[None], len(thetas), axis=0)
    out[:, _TH] = thetas
    for row, q in zip(out, thetas, strict=True):
        row[_EF], row[_EF_R] = scene.fk(q)
    return out


def _mean_or_nan(x: list[float]) -> float:
    return float(np.mean(x)) if x else float("nan")


@torch.no_grad()
def line_signal(
    fm: nn.Module,
    im: nn.Module,
    tm_test: Trajectories,
    scene_cfg: SceneConfig,
    eval_cfg: EvalConfig,
    n_timesteps: int,
    episodes: int,
) -> dict[str, dict[str, float]]:
    """The straight-line measurements on the first ``episodes`` obstacle setups of ``tm_test``.

    Returns, for lines that collide in the simulator and for those that do not: their count, the
    mean collision score of the line and of the expert path, the fraction of setups where the line
    scores higher (``through_above_beside``), the mean EE distance (m) of the rectified and of the
    executed waypoints from the line's waypoints (``dev_rectified``, ``dev_executed``), and the mean
    over waypoints of the largest joint difference (rad) of the rectified line (``theta_rectified``).
    """
    fm, im = fm.cpu().eval(), im.cpu().eval()
    has_head = hasattr(fm, "collision_logit")
    rows: dict[bool, dict[str, list[float]]] = {True: {}, False: {}}
    idx = np.flatnonzero(tm_test.has_obstacle)[:episodes]
    with Scene(scene_cfg) as scene:
        for i in idx:
            expert = tm_test.states[i]  # (L, 29)
            s0, sT = expert[0], expert[-1]
            line = interpolate(s0[_TH], sT[_TH], n=n_timesteps + 1)  # (T+1, 7)
            states = _line_states(scene, s0, line)
            raw = torch.as_tensor(states[1:-1]).float()
            raw[:, _MGT] = _MGT_OFF_LOGIT
            rect = rectify(raw[None], torch.as_tensor(s0).float()[None], fm, im).states[0].double().numpy()
            ep = execute(scene, Setup.from_state(s0, sT[_TH]), line[1:], "cfg", eval_cfg)
            row = rows[bool(ep.collided)]
            row.setdefault("dev_rectified", []).append(
                float(np.linalg.norm(rect[:, _EF] - states[1:-1, _EF], axis=1).mean())
            )
            row.setdefault("theta_rectified", []).append(
                float(np.abs(rect[:, _TH] - line[1:-1]).max(axis=1).mean())
            )
            row.setdefault("dev_executed", []).append(
                float(np.linalg.norm(ep.executed_xyz[:-1] - states[1:-1, _EF], axis=1).mean())
            )
            if has_head:
                through, beside = _collision_score(fm, states), _collision_score(fm, expert)
                row.setdefault("p_line", []).append(through)
                row.setdefault("p_expert", []).append(beside)
                row.setdefault("through_above_beside", []).append(float(through > beside))
    keys = ("dev_rectified", "theta_rectified", "dev_executed", "p_line", "p_expert", "through_above_beside")
    return {
        name: {
            "n": len(rows[flag].get("dev_executed", [])),
            **{k: _mean_or_nan(rows[flag].get(k, [])) for k in keys},
        }
        for name, flag in (("colliding_lines", True), ("free_lines", False))
    }


__all__ = ["BLOCKED_RATIO", "FREE_RATIO", "MOVING", "blocked_joint_errors", "line_signal"]
