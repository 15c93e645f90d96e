"""Geometric metrics of predicted end-effector paths (SPEC §7.2, paper Sec. 4 "first evaluation phase").

Inputs are the TM's predicted EE points ``P`` (B, K, 3) (``K = T-1``: ŝ_1 .. ŝ_{T-1}, endpoints *not*
included) and the true start / goal EE positions (B, 3). Per trajectory:

- ``d_init`` = |P_1 - ef_0|, ``d_goal`` = |P_K - ef_T| (m).
- ``step_mean`` / ``step_std`` / ``step_max``: sizes of the K-1 steps *between predicted points* (m).
- ``angle_mean``: mean over consecutive segment pairs of ``180° - turning angle`` (180° = straight on,
  0° = full reversal, as in the paper). Pairs with a (numerically) zero-length segment have no angle
  and are skipped.
- tail: ``eff_length`` = (index of the last step larger than ``move_threshold``) / (K-1), i.e. the share
  of the horizon before the path stops moving; ``unused_frac`` = 1 - eff_length; ``stationary_frac`` =
  share of all steps below the threshold (also those in the middle).
- exploitation indicators (paper Fig. 2): ``oscillation_frac`` = share of consecutive moving segment
  pairs that reverse (cos < -0.5); ``backtrack_frac`` = share of moving steps with negative progress
  along the true start->goal direction; ``final_jump`` = the last predicted point's distance to ef_T
  relative to the mean step (a path that idles and then "heaps" to the goal scores high).

:func:`aggregate` averages per setup (``codec.has_obstacle`` on ``s_0``), keys ``"<setup>/<metric>"``
with setup in ``obstacle`` / ``none`` / ``all``; a setup absent from the batch is left out. Vectorised
numpy (torch tensors are accepted and converted).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import torch

from neuroplan.codec import STATE, has_obstacle
from neuroplan.data.tables import Trajectories
from neuroplan.evaluation.polyline import step_lengths, turning_angles
from neuroplan.models.tm_inference import plan
from neuroplan.names import ALL_SETUPS, SETUPS

MOVE_THRESHOLD_M = 0.002  # a step below 2 mm counts as "not moving"
_ZERO_LEN = 1e-9  # m; below this a segment has no direction
OSCILLATION_COS = -0.5  # consecutive segments turning by more than 120 degrees count as a reversal
METRICS = (
    "d_init",
    "d_goal",
    "step_mean",
    "step_std",
    "step_max",
    "angle_mean",
    "eff_length",
    "unused_frac",
    "stationary_frac",
    "oscillation_frac",
    "backtrack_frac",
    "final_jump",
)


def _np(x: object) -> np.ndarray:
    if hasattr(x, "detach"):
        x = x.detach().cpu().numpy()  # type: ignore[union-attr]
    return np.asarray(x, dtype=np.float64)


def _nanmean(x: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """Row mean of ``x`` (B, K) over ``mask``; NaN for rows with an empty mask."""
    n = mask.sum(-1)
    s = np.where(mask, x, 0.0).sum(-1)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(n > 0, s / np.maximum(n, 1), np.nan)


def path_metrics(
    pred_ef: np.ndarray, ef0: np.ndarray, efT: np.ndarray, move_threshold: float = MOVE_THRESHOLD_M
) -> dict[str, np.ndarray]:
    """Per-trajectory metrics: ``pred_ef`` (B, K, 3), K >= 3, true ``ef0``/``efT`` (B, 3) -> (B,) each."""
    P, ef0, efT = _np(pred_ef), _np(ef0), _np(efT)
    v = np.diff(P, axis=1)  # (B, K-1, 3)
    step = step_lengths(P)  # (B, K-1)
    n_steps = step.shape[1]
    angle, has_dir = turning_angles(P, _ZERO_LEN)  # (B, K-2), 180 = straight on
    cos = np.cos(np.radians(180.0 - np.nan_to_num(angle, nan=0.0)))  # turn cosine between segments
    moving = step > move_threshold  # (B, K-1)
    moving_pair = moving[:, :-1] & moving[:, 1:]
    # Index (1-based) of the last moving step; 0 when the path never moves.
    last = np.where(moving.any(-1), n_steps - np.argmax(moving[:, ::-1], axis=-1), 0)
    eff = last / n_steps
    chord = efT - ef0
    direction = chord / np.maximum(np.linalg.norm(chord, axis=-1, keepdims=True), _ZERO_LEN)
    progress = (v * direction[:, None]).sum(-1)  # (B, K-1)
    d_goal = np.linalg.norm(P[:, -1] - efT, axis=-1)
    step_mean = step.mean(-1)
    return {
        "d_init": np.linalg.norm(P[:, 0] - ef0, axis=-1),
        "d_goal": d_goal,
        "step_mean": step_mean,
        "step_std": step.std(-1),
        "step_max": step.max(-1),
        "angle_mean": _nanmean(angle, has_dir),
        "eff_length": eff,
        "unused_frac": 1.0 - eff,
        "stationary_frac": (~moving).mean(-1),
        "oscillation_frac": _nanmean((cos < OSCILLATION_COS).astype(float), moving_pair),
        "backtrack_frac": _nanmean((progress < 0).astype(float), moving),
        "final_jump": d_goal / np.maximum(step_mean, _ZERO_LEN),
    }


def aggregate(per_traj: dict[str, np.ndarray], obstacle: np.ndarray) -> dict[str, float]:
    """Mean of each per-trajectory metric (NaNs ignored) per setup -> ``{"obstacle/d_goal": ...}``."""
    obstacle = np.asarray(obstacle, dtype=bool)
    out: dict[str, float] = {}
    masks = {"no_obstacle": ~obstacle, "obstacle": obstacle, ALL_SETUPS: np.ones_like(obstacle)}
    for setup, mask in ((s, masks[s]) for s in (*SETUPS, ALL_SETUPS)):
        if not mask.any():
            continue
        out[f"{setup}/n"] = float(mask.sum())
        for name, values in per_traj.items():
            vals = values[mask]
            vals = vals[np.isfinite(vals)]
            out[f"{setup}/{name}"] = float(vals.mean()) if len(vals) else float("nan")
    return out


def geometric_metrics(
    pred_states: np.ndarray, s0: np.ndarray, sT: np.ndarray, move_threshold: float = MOVE_THRESHOLD_M
) -> dict[str, float]:
    """Aggregated metrics from predicted states (B, T-1, 29) and the queries ``s0``, ``sT`` (B, 29)."""
    ef = STATE["ef_xyz"].slice
    pred, s0, sT = _np(pred_states), _np(s0), _np(sT)
    per = path_metrics(pred[..., ef], s0[:, ef], sT[:, ef], move_threshold)
    return aggregate(per, has_obstacle(s0))


def evaluate_tm(model: torch.nn.Module, eval_set: Trajectories, n_queries: int) -> dict[str, float]:
    """Geometric metrics of ``model``'s plans for the first ``n_queries`` of ``eval_set``."""
    sub = eval_set.subset(np.arange(min(n_queries, len(eval_set))))
    s0, sT = sub.endpoints()
    return geometric_metrics(plan(model, s0, sT), s0, sT)


def tm_eval_fn(
    eval_set: Trajectories | None, n_queries: int, every: int, last_epoch: int
) -> Callable[[torch.nn.Module, int], dict[str, float]] | None:
    """The training loop's ``eval_fn``: ``tm_eval/<setup>/<metric>`` every ``every`` epochs and after
    ``last_epoch`` (with no epochs: once, before training). ``None`` without an evaluation set."""
    if eval_set is None or len(eval_set) == 0:
        return None

    def eval_fn(model: torch.nn.Module, epoch: int) -> dict[str, float]:
        due = epoch == last_epoch or (epoch > 0 and epoch % every == 0)
        if not due:
            return {}
        return {f"tm_eval/{k}": v for k, v in evaluate_tm(model, eval_set, n_queries).items()}

    return eval_fn


__all__ = [
    "METRICS",
    "MOVE_THRESHOLD_M",
    "aggregate",
    "evaluate_tm",
    "geometric_metrics",
    "path_metrics",
    "tm_eval_fn",
]
