"""TM training objectives: ground-truth resampling and the loss of each phase (SPEC §5, paper Eq. LTM).

Resampling (supervised targets). D3 expert trajectories have a variable number of states
``L_i <= max_states`` while the TM always predicts ``n = n_timesteps`` intermediate states. The TM's
ŝ_k (k = 1..n) is placed at normalised time ``u_k = k / (n + 1)`` (s_0 at 0, s_T at 1, evenly spaced --
the same convention as the TM's start->goal blend), and each ground-truth trajectory, whose state j
sits at ``j / (L_i - 1)``, is resampled at those times:

- ``theta`` and every xyz slot: linear interpolation in time;
- quaternion slots: normalised lerp of the two neighbours, sign-aligned, then canonical (w >= 0); the
  "no obstacle" sentinel stays the sentinel;
- ``mgt``: the nearest ground-truth state, clamped to the *intermediate* states (never s_T): the expert
  switches the magnet on only with the last action, so plain "nearest" would mark the last resampled
  states of short trajectories as magnet-on, which the expert never does before s_T.

Losses (per batch, scalars):

- ``L_init = MSE(θ̂_1, θ_0) + w_ef · MSE(ef̂_1, ef_0)``, ``L_goal`` likewise for ŝ_{T-1} vs s_T;
- supervised: ``L_s(ŝ, resampled s) + w_init·L_init + w_goal·L_goal``;
- priors: ``w_init·L_init + w_goal·L_goal + priors(EE path with true endpoints)``;
- rectify: ``mean_t L_s(ŝ_t, s̃_t) + w_init·L_init + w_goal·L_goal (+ scale · priors)
  (+ w_col · L_col)``, where ``L_col = mean_t p_col(ŝ_{t-1}, θ̂_t − θ̂_{t-1})`` is the frozen FM's
  predicted collision probability of every proposed step against the query's box, ``s_0 -> ŝ_1``
  and ``ŝ_{T-1} -> s_T`` included (TM6). The step is the proposal's own joint change (no IM in
  between), so the gradient reaches θ̂ directly and points away from where the robot learned that it
  touches the box.
  ``variant.rectification`` picks the rectified target s̃ (the paper's recursion, or one of the
  joint-keeping ones of :mod:`neuroplan.training.joint_keeping`, passed in as a ``rectifier``),
  ``variant.collision_head`` whose probability ``L_col`` averages (the FM's, the contact head's or the
  distance head's).
``L_s`` is ``neuroplan.models.losses.state_loss`` (BCE-with-logits on the mgt logit, so every mgt target is
kept in [0, 1]: the rectified mgt is already a probability).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import torch

from neuroplan.codec import QUAT_HEADS, QUAT_REFERENCE, STATE, canonical_quat
from neuroplan.config import TMConfig, VariantConfig
from neuroplan.models.losses import state_loss
from neuroplan.models.tm import logits_to_probs
from neuroplan.training.priors import ee_path_with_endpoints, geometric_prior_loss
from neuroplan.training.query_box import with_query_box
from neuroplan.training.rectification import Rectified, frozen, rectify

# A non-recursive variant's target: ``(pred_raw, s0, fm, stop_gradient) -> Rectified``, built by the
# caller (neuroplan.training.joint_keeping.make_rectifier), so the paper's TMs need no kinematics here.
Rectifier = Callable[[torch.Tensor, torch.Tensor, torch.nn.Module, bool], Rectified]

_THETA, _EF, _MGT = STATE["theta"].slice, STATE["ef_xyz"].slice, STATE["mgt"].slice


def resample_trajectory(states: np.ndarray, n: int) -> np.ndarray:
    """Ground-truth states (L, 29), L >= 2 (incl. s_0 and s_T) -> n intermediate states (n, 29)."""
    states = np.asarray(states, dtype=np.float64)
    last = len(states) - 1  # index of s_T
    pos = np.arange(1, n + 1) / (n + 1) * last  # (n,) fractional ground-truth index
    lo = np.clip(np.floor(pos).astype(int), 0, max(last - 1, 0))
    hi = np.minimum(lo + 1, last)
    w = (pos - lo)[:, None]  # (n, 1)
    a, b = states[lo], states[hi]  # (n, 29)
    out = (1 - w) * a + w * b
    for head in QUAT_HEADS:
        qa, qb = a[:, head.slice], b[:, head.slice]
        qb = np.where((qa * qb).sum(-1, keepdims=True) < 0, -qb, qb)
        # Only real quaternions: the "no obstacle" sentinel (-2)*4 must stay the sentinel.
        unit = np.isclose(np.linalg.norm(qa, axis=-1), 1.0, atol=1e-3)[:, None]
        out[:, head.slice] = np.where(
            unit, canonical_quat((1 - w) * qa + w * qb, QUAT_REFERENCE[head.name]), out[:, head.slice]
        )
    nearest = np.clip(np.rint(pos).astype(int), min(1, last - 1), max(last - 1, 0))
    out[:, _MGT] = states[nearest, _MGT]
    return out


def resample_all(trajectories: list[np.ndarray], n: int) -> np.ndarray:
    """N ground-truth trajectories (L_i, 29) -> (N, n, 29) resampled intermediate states."""
    return np.stack([resample_trajectory(s, n) for s in trajectories])


def endpoint_losses(
    pred: torch.Tensor, s0: torch.Tensor, sT: torch.Tensor, w_ef: float
) -> tuple[torch.Tensor, torch.Tensor]:
    """``L_init(ŝ_1, s_0)`` and ``L_goal(ŝ_{T-1}, s_T)`` for ``pred`` (B, T-1, 29), ``s0``/``sT`` (B, 29)."""

    def term(s_hat: torch.Tensor, s: torch.Tensor) -> torch.Tensor:
        theta = (s_hat[:, _THETA] - s[:, _THETA]).pow(2).mean()
        ef = (s_hat[:, _EF] - s[:, _EF]).pow(2).mean()
        return theta + w_ef * ef

    return term(pred[:, 0], s0), term(pred[:, -1], sT)


def collision_loss(
    pred: torch.Tensor, s0: torch.Tensor, sT: torch.Tensor, fm: torch.nn.Module
) -> torch.Tensor:
    """``L_col``: mean predicted collision probability of the T steps of ``s_0, ŝ_1..ŝ_{T-1}, s_T``.

    ``pred`` (B, T-1, 29) raw TM output; gradients flow into ``pred``, never into the weights of
    ``fm`` (any module with ``collision_logit(s, a)``: the FM or the contact head). Every step is
    scored against the query's box (``s_0``'s, :func:`~neuroplan.training.query_box.with_query_box`),
    never the box slots the TM predicts: otherwise the TM lowers ``L_col`` by moving the box.
    """
    path = torch.cat([s0[:, None], logits_to_probs(pred), sT[:, None]], dim=1)  # (B, T+1, 29)
    path = with_query_box(path)  # the predicted box slots get no gradient from L_col
    dtheta = path[:, 1:, _THETA] - path[:, :-1, _THETA]  # (B, T, 7)
    action = torch.cat([dtheta, torch.zeros_like(dtheta[..., :1])], dim=-1)  # (B, T, 8), magnet unchanged
    with frozen(fm):
        logit = fm.collision_logit(path[:, :-1], action)  # (B, T)
    return torch.sigmoid(logit).mean()


def _clamp_mgt(target: torch.Tensor) -> torch.Tensor:
    """Keep the mgt target a valid BCE probability (out of place)."""
    mgt = target[..., _MGT].clamp(0.0, 1.0)
    return torch.cat([target[..., : _MGT.start], mgt, target[..., _MGT.stop :]], dim=-1)


def phase_loss(
    phase: str,
    pred: torch.Tensor,
    s0: torch.Tensor,
    sT: torch.Tensor,
    tm_cfg: TMConfig,
    variant: VariantConfig,
    gt: torch.Tensor | None = None,
    fm: torch.nn.Module | None = None,
    im: torch.nn.Module | None = None,
    rectifier: Rectifier | None = None,
    contact: torch.nn.Module | None = None,
) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
    """Loss of one batch for ``phase`` in {"supervised", "priors", "rectify"} -> (scalar, its terms).

    The terms are detached scalar tensors (no host sync per batch); the total is not among them.

    ``pred`` (B, T-1, 29) raw TM output; ``gt`` (B, T-1, 29) resampled ground truth (supervised only);
    ``fm``/``im`` the frozen pair (rectify only); ``rectifier`` the target of a joint-keeping
    rectification; ``contact`` the head ``variant.collision_head`` ``contact`` or ``distance`` weighs.
    """
    s0, sT = s0.to(pred), sT.to(pred)
    l_init, l_goal = endpoint_losses(pred, s0, sT, tm_cfg.w_ef)
    total = tm_cfg.w_init * l_init + tm_cfg.w_goal * l_goal
    logs = {"l_init": l_init.detach(), "l_goal": l_goal.detach()}
    prior_scale = 0.0
    if phase == "supervised":
        if gt is None:
            raise ValueError("supervised phase needs resampled ground truth")
        l_s, _ = state_loss(pred, _clamp_mgt(gt.to(pred)))
        total = total + l_s
        logs["l_state"] = l_s.detach()
    elif phase == "priors":
        prior_scale = 1.0
    elif phase == "rectify":
        if fm is None or (im is None and variant.rectification == "recursive"):
            raise ValueError("rectify phase needs the FM and IM")
        if variant.rectification == "recursive":
            rect = rectify(pred, s0, fm, im, stop_gradient=tm_cfg.stop_gradient)
        elif rectifier is None:
            raise ValueError(f"rectification {variant.rectification} needs its rectifier")
        else:
            rect = rectifier(pred, s0, fm, tm_cfg.stop_gradient)
        l_rect, _ = state_loss(pred, _clamp_mgt(rect.states.to(pred)))
        total = total + l_rect
        logs["l_rect"] = l_rect.detach()
        prior_scale = variant.rectify_prior_scale
        if variant.w_col > 0:
            head = fm if variant.collision_head == "fm" else contact
            if head is None:
                raise ValueError(f"collision_head: {variant.collision_head} needs its head (contact=)")
            l_col = collision_loss(pred, s0, sT, head)
            total = total + variant.w_col * l_col
            logs["l_col"] = l_col.detach()
    else:
        raise ValueError(f"unknown TM phase {phase!r}; use supervised, priors or rectify")
    if prior_scale > 0:
        path = ee_path_with_endpoints(pred[..., _EF], s0[:, _EF], sT[:, _EF])  # (B, T+1, 3)
        l_prior, terms = geometric_prior_loss(path, tm_cfg.priors, scale=prior_scale)
        total = total + l_prior
        logs["l_prior"] = l_prior.detach()
        logs.update({f"prior_{k}": v.detach() for k, v in terms.items()})
    return total, logs


__all__ = ["collision_loss", "endpoint_losses", "phase_loss", "resample_all", "resample_trajectory"]
