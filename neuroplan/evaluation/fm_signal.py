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
from neuroplan.training.contact import reliability
from neuroplan.training.joint_keeping import Tracking, rectify_with, tracking_constants

BLOCKED_RATIO = 0.5  # a joint realising less than half its commanded step is blocked
FREE_RATIO = 0.8  # ... and one realising at least 80 % of it moved freely
MOVING = 0.25  # only joints commanded at least a quarter of dq_max are judged
_MGT_OFF_LOGIT = -20.0  # a line's intermediate states have the magnet off (logit of ~0)
_TH, _MGT = STATE["theta"].slice, STATE["mgt"].slice
_EF, _EF_R = STATE["ef_xyz"].slice, STATE["ef_R"].slice
_BASE_KEYS = (
    "dev_rectified",
    "theta_rectified",
    "dev_executed",
    "p_line",
    "p_expert",
    "through_above_beside",
)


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


def _rectified_offsets(
    mode: str,
    fm: nn.Module,
    im: nn.Module,
    track: Tracking | None,
    s0: np.ndarray,
    states: np.ndarray,
    contact: nn.Module | None,
) -> tuple[np.ndarray, np.ndarray]:
    """Per line, the mean EE distance (m) and the mean largest joint difference (rad) of the
    ``mode``-rectified line from the line's own intermediate waypoints: two (B,) arrays for
    ``states`` (B, T+1, 29), the lines, and ``s0`` (B, 29). The lines are rectified as one batch."""
    raw = torch.as_tensor(states[:, 1:-1]).float()
    raw[..., _MGT] = _MGT_OFF_LOGIT
    s0_t = torch.as_tensor(s0).float()
    rect = rectify_with(mode, raw, s0_t, fm, im, track, contact=contact).states.double().numpy()
    dev = np.linalg.norm(rect[..., _EF] - states[:, 1:-1, _EF], axis=-1).mean(axis=-1)
    return dev, np.abs(rect[..., _TH] - states[:, 1:-1, _TH]).max(axis=-1).mean(axis=-1)


@torch.no_grad()
def line_signal(
    fm: nn.Module,
    im: nn.Module,
    tm_test: Trajectories,
    scene_cfg: SceneConfig,
    eval_cfg: EvalConfig,
    n_timesteps: int,
    episodes: int,
    rectifications: tuple[str, ...] = ("recursive",),
    heads: dict[str, nn.Module] | None = None,
) -> dict[str, dict[str, float]]:
    """The straight-line measurements on the first ``episodes`` obstacle setups of ``tm_test``.

    Returns, for lines that collide in the simulator and for those that do not: their count, the
    mean collision score of the line and of the expert path, the fraction of setups where the line
    scores higher (``through_above_beside``), the mean EE distance (m) of the rectified and of the
    executed waypoints from the line's waypoints (``dev_rectified``, ``dev_executed``), and the mean
    over waypoints of the largest joint difference (rad) of the rectified line (``theta_rectified``).
    Those are the paper's recursion's and the FM head's. Each further rectification of
    ``rectifications`` adds ``dev_rectified__<mode>`` and ``theta_rectified__<mode>``; each of
    ``heads`` (name -> a module with ``collision_logit``) adds ``p_line__<name>``, ``p_expert__<name>``
    and ``through_above_beside__<name>``.
    """
    fm, im = fm.cpu().eval(), im.cpu().eval()
    scorers = {"": fm} if hasattr(fm, "collision_logit") else {}
    scorers.update({f"__{k}": h.cpu().eval() for k, h in (heads or {}).items()})
    contact = (heads or {}).get("contact")
    modes = {"": "recursive", **{f"__{m}": m for m in rectifications if m != "recursive"}}
    if contact is None:
        modes = {k: m for k, m in modes.items() if not m.startswith("contact_")}  # they need the head
    track = tracking_constants(scene_cfg, eval_cfg)
    rows: dict[bool, dict[str, list[float]]] = {True: {}, False: {}}
    idx = np.flatnonzero(tm_test.has_obstacle)[:episodes]
    lines, starts, flags = [], [], []
    with Scene(scene_cfg) as scene:
        for i in idx:
            expert = tm_test.states[i]  # (L, 29)
            s0, sT = expert[0], expert[-1]
            line = interpolate(s0[_TH], sT[_TH], n=n_timesteps + 1)  # (T+1, 7)
            states = _line_states(scene, s0, line)
            ep = execute(scene, Setup.from_state(s0, sT[_TH]), line[1:], "cfg", eval_cfg)
            # The paper's recursion one line at a time, as this measurement always ran it.
            dev, dth = _rectified_offsets("recursive", fm, im, track, s0[None], states[None], None)
            vals = {"dev_rectified": float(dev[0]), "theta_rectified": float(dth[0])}
            lines.append(states)
            starts.append(s0)
            flags.append(bool(ep.collided))
            vals["dev_executed"] = float(
                np.linalg.norm(ep.executed_xyz[:-1] - states[1:-1, _EF], axis=1).mean()
            )
            for suffix, head in scorers.items():
                through, beside = _collision_score(head, states), _collision_score(head, expert)
                vals[f"p_line{suffix}"], vals[f"p_expert{suffix}"] = through, beside
                vals[f"through_above_beside{suffix}"] = float(through > beside)
            for k, v in vals.items():
                rows[bool(ep.collided)].setdefault(k, []).append(v)
    for suffix, mode in modes.items():
        if not suffix or not lines:
            continue
        dev, dth = _rectified_offsets(mode, fm, im, track, np.stack(starts), np.stack(lines), contact)
        for flag, d, t in zip(flags, dev, dth, strict=True):
            rows[flag].setdefault(f"dev_rectified{suffix}", []).append(float(d))
            rows[flag].setdefault(f"theta_rectified{suffix}", []).append(float(t))
    keys = {*_BASE_KEYS, *rows[True], *rows[False]}  # every group lists every measured key
    return {
        name: {
            "n": len(rows[flag].get("dev_executed", [])),
            **{k: _mean_or_nan(v) for k, v in sorted(rows[flag].items())},
            **{k: float("nan") for k in keys if k not in rows[flag]},
        }
        for name, flag in (("colliding_lines", True), ("free_lines", False))
    }


@torch.no_grad()
def head_calibration(
    heads: dict[str, nn.Module], test: Transitions, labels: dict[str, np.ndarray]
) -> dict[str, dict[str, list[dict[str, float]]]]:
    """Reliability curves on the FM/IM test set: per head and per label (name -> (N,) bool), the
    binned predicted probability against the observed rate
    (:func:`neuroplan.training.contact.reliability`)."""
    s, a = torch.as_tensor(test.s).float(), torch.as_tensor(test.a).float()
    out = {}
    for name, head in heads.items():
        p = torch.sigmoid(head.cpu().eval().collision_logit(s, a)).double().numpy()
        out[name] = {lab: reliability(p, np.asarray(y, dtype=np.float64)) for lab, y in labels.items()}
    return out


__all__ = ["BLOCKED_RATIO", "FREE_RATIO", "MOVING", "blocked_joint_errors", "head_calibration", "line_signal"]
