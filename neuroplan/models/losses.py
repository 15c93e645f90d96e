"""Losses on state / action vectors (SPEC §5) and the geodesic angle used by evaluation.

``state_loss`` works on any leading shape ``(..., 29)`` -- ``(B, 29)`` for the FM, ``(B, T, 29)`` for
the trajectory model -- with an optional mask over the leading dimensions for padded sequences.
"""

from __future__ import annotations

from collections.abc import Mapping

import torch
import torch.nn.functional as nnf
from torch import Tensor

from neuroplan.codec import ACTION, STATE_DIM, STATE_HEADS, Head


def _masked_mean(x: Tensor, mask: Tensor | None) -> Tensor:
    """Mean of per-sample values ``x`` (...,) over samples where ``mask`` (...,) is true."""
    if mask is None:
        return x.mean()
    m = mask.to(x.dtype)
    # clamp: an all-false mask gives 0, not NaN, so a padded-out batch cannot poison training
    return (x * m).sum() / m.sum().clamp_min(1.0)


def chordal(q_hat: Tensor, q: Tensor) -> Tensor:
    """Sign-invariant chordal quaternion loss ``1 - |q̂ᵀq|`` per sample. # (..., 4), (..., 4) -> (...,)

    Both sides are normalised first: predictions are unit already, but the "no obstacle" target is the
    sentinel ``[-2]*4``; normalised it is a fixed point of the sphere, so a model that passes the
    sentinel through (as :class:`~neuroplan.models.fm.ForwardModel` does) scores exactly 0.
    """
    dot = (nnf.normalize(q_hat, dim=-1) * nnf.normalize(q, dim=-1)).sum(dim=-1)
    return 1.0 - dot.abs()


def head_loss(head: Head, pred: Tensor, target: Tensor) -> Tensor:
    """Per-sample loss of one head. # (..., size), (..., size) -> (...,)"""
    if head.loss == "mse":
        return (pred - target).pow(2).mean(dim=-1)
    if head.loss == "bce":
        return nnf.binary_cross_entropy_with_logits(pred, target, reduction="none").mean(dim=-1)
    if head.loss == "chordal":
        return chordal(pred, target)
    raise ValueError(f"unknown loss kind {head.loss!r} for head {head.name}")  # pragma: no cover


def state_loss(
    pred: Tensor,
    target: Tensor,
    weights: Mapping[str, float] | None = None,
    mask: Tensor | None = None,
) -> tuple[Tensor, dict[str, Tensor]]:
    """``L_s`` between a raw predicted state and a target state.

    Args:
        pred: (..., 29) raw model output -- the ``mgt`` slot is a LOGIT.
        target: (..., 29) target state (``mgt`` in {0, 1}).
        weights: per-head weights; a missing head weighs 1.
        mask: optional (...,) bool/float over the leading dims; masked-out samples are ignored.

    Returns:
        ``(loss, per_head)``: ``loss = sum_h w_h L_h / k`` over the k = 8 heads, so that the unweighted
        case is exactly the mean over heads of SPEC §5 and a weight is an absolute multiplier (raising one
        head's weight does not shrink the others). ``per_head[name]`` is the *unweighted* scalar ``L_h``.
    """
    if pred.shape != target.shape or pred.shape[-1] != STATE_DIM:
        raise ValueError(
            f"state_loss expects matching (..., {STATE_DIM}) tensors, got "
            f"{tuple(pred.shape)} and {tuple(target.shape)}"
        )
    weights = weights or {}
    unknown = set(weights) - {h.name for h in STATE_HEADS}
    if unknown:
        raise ValueError(f"unknown head weight(s) {sorted(unknown)}")
    per_head: dict[str, Tensor] = {}
    total = pred.new_zeros(())
    for h in STATE_HEADS:
        lh = _masked_mean(head_loss(h, pred[..., h.slice], target[..., h.slice]), mask)
        per_head[h.name] = lh
        total = total + float(weights.get(h.name, 1.0)) * lh
    return total / len(STATE_HEADS), per_head


def action_loss(
    pred: Tensor,
    target: Tensor,
    dtheta_weight: float = 7.0,
    dmgt_weight: float = 1.0,
    mask: Tensor | None = None,
) -> tuple[Tensor, dict[str, Tensor]]:
    """IM loss ``w_dθ · MSE(dtheta) + w_dm · MSE(dmgt)`` in physical units. # (..., 8), (..., 8)

    Returns ``(loss, {"dtheta": MSE, "dmgt": MSE})`` (unweighted per-head terms).
    """
    dt, dm = ACTION["dtheta"].slice, ACTION["dmgt"].slice
    l_dt = _masked_mean((pred[..., dt] - target[..., dt]).pow(2).mean(dim=-1), mask)
    l_dm = _masked_mean((pred[..., dm] - target[..., dm]).pow(2).mean(dim=-1), mask)
    return dtheta_weight * l_dt + dmgt_weight * l_dm, {"dtheta": l_dt, "dmgt": l_dm}


def geodesic_angle(q1: Tensor, q2: Tensor) -> Tensor:
    """Rotation angle between two quaternions, ``2 acos(|q̂1·q̂2|)`` in rad, in [0, pi]. # (..., 4) -> (...,)

    Inputs are normalised first (so the obstacle sentinel compares equal to itself); the dot product is
    clamped to [0, 1] because rounding can push it just above 1, where acos is NaN.
    """
    dot = (nnf.normalize(q1.double(), dim=-1) * nnf.normalize(q2.double(), dim=-1)).sum(dim=-1)
    return (2.0 * torch.acos(dot.abs().clamp(0.0, 1.0))).to(q1.dtype)
