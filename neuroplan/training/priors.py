"""End-effector geometric priors (SPEC §5 "Geometric priors", paper Sec. 4 exploitation mitigation).

All terms act on an EE path ``P`` (B, T, 3) whose first and last points are the true start and goal EE
positions (the TM's predictions lie in between), so the jump into the goal is part of the path. With
segments ``v_k = P_{k+1} - P_k`` (B, T-1, 3), lengths ``l_k = |v_k|`` and ``D = |P_{T-1} - P_0|``:

- ``spacing``   Var(l) / mean(l)^2 -- squared coefficient of variation; 0 for evenly spaced waypoints.
- ``step_cap``  mean(relu(l - c) / c)^2 with ``c = step_cap_m``; relative excess so the weight is
  unit-free (a 1 cm excess in metres squared would be negligible at any sensible weight).
- ``angle``     mean(1 - cos(v_k, v_{k+1})); 0 straight on, 2 for a full reversal.
- ``length``    sum(l) / D - 1; 0 for the straight line.
- ``backtrack`` sum(relu(-v_k . d)) / D  +  mean(relu(-cos(v_k, v_{k+1}))) with ``d`` the unit
  start->goal direction: negative progress plus reversal of consecutive segments (oscillation).

Each term is ~0 on an evenly spaced straight path and positive on zig-zag / oscillating paths; every
term has its own weight (``PriorWeights``) and the total is their weighted sum. Small epsilons keep
the gradients finite for stationary (zero-length) segments; a stationary segment has no direction, so
``angle`` counts such a pair as a 90° turn -- which deliberately also penalises an idle tail.
"""

from __future__ import annotations

import torch

from neuroplan.config import PriorWeights

PRIOR_TERMS = ("spacing", "step_cap", "angle", "length", "backtrack")
_EPS_LEN = 1e-4  # m; smooths |v| so that a stationary step has a finite gradient
_MIN_STRAIGHT = 1e-2  # m; floors D so that a start ~ goal query does not divide by ~0


def _lengths(v: torch.Tensor) -> torch.Tensor:
    """(..., 3) -> smooth norm (...)."""
    return torch.sqrt((v * v).sum(-1) + _EPS_LEN**2)


def _consecutive_cos(v: torch.Tensor) -> torch.Tensor:
    """Segments (B, K, 3) -> cos between consecutive segments (B, K-1); 0 for stationary pairs."""
    u = v / _lengths(v)[..., None]  # (B, K, 3)
    return (u[:, :-1] * u[:, 1:]).sum(-1)


def prior_terms(path: torch.Tensor, step_cap_m: float) -> dict[str, torch.Tensor]:
    """Unweighted prior terms, each a scalar mean over the batch, for ``path`` (B, T, 3), T >= 3."""
    v = path[:, 1:] - path[:, :-1]  # (B, T-1, 3)
    lengths = _lengths(v)  # (B, T-1)
    mean_len = lengths.mean(-1)  # (B,)
    chord = path[:, -1] - path[:, 0]  # (B, 3)
    straight = _lengths(chord).clamp_min(_MIN_STRAIGHT)  # (B,)
    direction = chord / straight[:, None]  # (B, 3)
    cos = _consecutive_cos(v)  # (B, T-2)
    progress = (v * direction[:, None]).sum(-1)  # (B, T-1)
    return {
        "spacing": (lengths.var(-1, unbiased=False) / mean_len.pow(2).clamp_min(1e-12)).mean(),
        "step_cap": (torch.relu(lengths - step_cap_m) / step_cap_m).pow(2).mean(),
        "angle": (1.0 - cos).mean(),
        "length": torch.relu(lengths.sum(-1) / straight - 1.0).mean(),
        "backtrack": (torch.relu(-progress).sum(-1) / straight).mean() + torch.relu(-cos).mean(),
    }


def geometric_prior_loss(
    path: torch.Tensor, weights: PriorWeights, scale: float = 1.0
) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
    """Weighted prior loss on ``path`` (B, T, 3) -> (scalar total, unweighted terms).

    ``scale`` multiplies every weight (the variant's ``rectify_prior_scale`` in the rectify phase).
    """
    terms = prior_terms(path, weights.step_cap_m)
    total = sum(scale * getattr(weights, name) * terms[name] for name in PRIOR_TERMS)
    return total, terms  # type: ignore[return-value]


def ee_path_with_endpoints(pred_ef: torch.Tensor, ef0: torch.Tensor, efT: torch.Tensor) -> torch.Tensor:
    """Predicted EE points (B, T-1, 3) with the true start/goal (B, 3) at the ends -> (B, T+1, 3)."""
    ef0, efT = ef0.to(pred_ef), efT.to(pred_ef)
    return torch.cat([ef0[:, None], pred_ef, efT[:, None]], dim=1)


__all__ = ["PRIOR_TERMS", "ee_path_with_endpoints", "geometric_prior_loss", "prior_terms"]
