"""Losses and the geodesic angle on hand-computed values."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
import torch.nn.functional as nnf

from neuroplan.codec import STATE, STATE_DIM, STATE_HEADS
from neuroplan.models.losses import action_loss, chordal, geodesic_angle, state_loss


def _quat_z(angle: float) -> torch.Tensor:
    return torch.tensor([0.0, 0.0, math.sin(angle / 2), math.cos(angle / 2)], dtype=torch.float64)


def _state(rng: np.random.Generator, n: int) -> torch.Tensor:
    s = rng.normal(size=(n, STATE_DIM))
    for h in STATE_HEADS:
        if h.is_quaternion:
            s[:, h.slice] /= np.linalg.norm(s[:, h.slice], axis=1, keepdims=True)
    s[:, STATE["mgt"].slice] = rng.integers(0, 2, size=(n, 1))
    return torch.as_tensor(s)


def test_chordal_zero_for_q_and_minus_q() -> None:
    q = nnf.normalize(torch.tensor([[0.1, -0.4, 0.3, 0.8]]), dim=-1)
    assert chordal(q, q).item() == pytest.approx(0.0, abs=1e-7)
    assert chordal(-q, q).item() == pytest.approx(0.0, abs=1e-7)


def test_chordal_hand_value() -> None:
    # 90 deg about z vs identity: |q1.q2| = cos(45 deg)
    val = chordal(_quat_z(math.pi / 2)[None], _quat_z(0.0)[None]).item()
    assert val == pytest.approx(1 - math.cos(math.pi / 4), abs=1e-12)


def test_geodesic_angle_known_rotations() -> None:
    ident = _quat_z(0.0)
    assert geodesic_angle(_quat_z(math.pi / 2), ident).item() == pytest.approx(math.pi / 2, abs=1e-9)
    assert geodesic_angle(_quat_z(math.pi), ident).item() == pytest.approx(math.pi, abs=1e-6)
    assert geodesic_angle(-_quat_z(0.3), _quat_z(0.3)).item() == pytest.approx(0.0, abs=1e-6)
    # rounding above |dot| = 1 must not give NaN
    q = torch.tensor([0.0, 0.0, 0.0, 1.0 + 1e-7])
    assert torch.isfinite(geodesic_angle(q, q)).all()


def test_state_loss_matches_per_head_definitions() -> None:
    rng = np.random.default_rng(0)
    pred, target = _state(rng, 6), _state(rng, 6)
    loss, per = state_loss(pred, target)
    th, mg, q = STATE["theta"].slice, STATE["mgt"].slice, STATE["ef_R"].slice
    assert per["theta"].item() == pytest.approx(((pred[:, th] - target[:, th]) ** 2).mean().item())
    bce = nnf.binary_cross_entropy_with_logits(pred[:, mg], target[:, mg])
    assert per["mgt"].item() == pytest.approx(bce.item())
    dots = (pred[:, q] * target[:, q]).sum(-1).abs()
    assert per["ef_R"].item() == pytest.approx((1 - dots).mean().item())
    assert set(per) == {h.name for h in STATE_HEADS}
    assert loss.item() == pytest.approx(sum(v.item() for v in per.values()) / 8)


def test_state_loss_weights_and_sequences() -> None:
    rng = np.random.default_rng(1)
    pred, target = _state(rng, 12), _state(rng, 12)
    base, per = state_loss(pred, target)
    weighted, _ = state_loss(pred, target, {"theta": 3.0})
    assert weighted.item() == pytest.approx(base.item() + 2.0 * per["theta"].item() / 8)
    # (B, T, 29) gives the same as the flattened (B*T, 29)
    seq, _ = state_loss(pred.view(3, 4, STATE_DIM), target.view(3, 4, STATE_DIM))
    assert seq.item() == pytest.approx(base.item())
    # a mask drops rows
    mask = torch.zeros(12, dtype=torch.bool)
    mask[:5] = True
    masked, _ = state_loss(pred, target, mask=mask)
    assert masked.item() == pytest.approx(state_loss(pred[:5], target[:5])[0].item())
    with pytest.raises(ValueError):
        state_loss(pred, target, {"nope": 1.0})


def test_sentinel_obstacle_scores_zero() -> None:
    s = _state(np.random.default_rng(2), 3)
    s[:, STATE["o_xyz"].start : STATE["o_R"].start + 4] = -2.0
    _, per = state_loss(s, s.clone())
    assert per["o_R"].item() == pytest.approx(0.0, abs=1e-7)
    assert per["o_xyz"].item() == 0.0


def test_action_loss_by_hand() -> None:
    pred = torch.zeros(2, 8)
    target = torch.zeros(2, 8)
    target[:, :7] = 0.1
    target[0, 7] = 1.0
    loss, per = action_loss(pred, target, dtheta_weight=7.0, dmgt_weight=1.0)
    assert per["dtheta"].item() == pytest.approx(0.01)
    assert per["dmgt"].item() == pytest.approx(0.5)
    assert loss.item() == pytest.approx(7 * 0.01 + 0.5)
