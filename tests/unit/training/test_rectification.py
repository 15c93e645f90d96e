"""Rectification (SPEC §5): endpoints, shapes, frozen FM/IM, exactness for an exact FM/IM pair."""

from __future__ import annotations

import torch
from torch import nn

from neuroplan.codec import REDUCED_INDEX, STATE
from neuroplan.training.rectification import rectify

_TH, _MGT = STATE["theta"].slice, STATE["mgt"].slice
_EF = slice(STATE["ef_xyz"].start, STATE["ef_R"].slice.stop)  # 7 slots that hold M @ theta in the toy


class ToyFM(nn.Module):
    """Exact kinematic toy: theta' = theta + dtheta, (ef_xyz, ef_R) = M theta', rest copied."""

    def __init__(self, M: torch.Tensor) -> None:
        super().__init__()
        self.M = nn.Parameter(M.clone())

    def predict_state(self, s: torch.Tensor, a: torch.Tensor) -> torch.Tensor:  # (B, 29), (B, 8)
        theta = s[:, _TH] + a[:, :7]
        out = s.clone()
        out[:, _TH] = theta
        out[:, _MGT] = (s[:, _MGT] + a[:, 7:]).clamp(0, 1)
        out[:, _EF] = theta @ self.M.T
        return out


class ToyIM(nn.Module):
    """Exact inverse of :class:`ToyFM`: theta' = M^-1 (ef_xyz, ef_R) from the reduced next state."""

    def __init__(self, M: torch.Tensor) -> None:
        super().__init__()
        self.M = nn.Parameter(M.clone())

    def forward(self, s: torch.Tensor, s_next_reduced: torch.Tensor) -> torch.Tensor:  # -> (B, 8)
        full = torch.zeros(s.shape[0], 29, dtype=s.dtype)
        full[:, torch.as_tensor(REDUCED_INDEX)] = s_next_reduced
        theta_next = torch.linalg.solve(self.M, full[:, _EF].T).T
        return torch.cat([theta_next - s[:, _TH], torch.zeros(s.shape[0], 1, dtype=s.dtype)], dim=1)


def toy_pair(seed: int = 0) -> tuple[ToyFM, ToyIM]:
    g = torch.Generator().manual_seed(seed)
    M = torch.eye(7) + 0.3 * torch.randn(7, 7, generator=g)
    return ToyFM(M), ToyIM(M)


def _feasible(fm: ToyFM, B: int, T1: int, seed: int = 1) -> tuple[torch.Tensor, torch.Tensor]:
    """A start (B, 29) and a trajectory (B, T1, 29) produced by the toy dynamics itself."""
    g = torch.Generator().manual_seed(seed)
    s0 = torch.randn(B, 29, generator=g)
    s0[:, _MGT] = 0.0
    with torch.no_grad():
        s0[:, _EF] = s0[:, _TH] @ fm.M.T
        states, s = [], s0
        for _ in range(T1):
            a = torch.cat([0.05 * torch.randn(B, 7, generator=g), torch.zeros(B, 1)], dim=1)
            s = fm.predict_state(s, a)
            states.append(s)
    pred = torch.stack(states, dim=1)
    pred[..., _MGT] = -20.0  # raw TM output: the mgt slot is a logit (sigmoid ~ 0)
    return s0, pred


def test_shapes_and_fixed_endpoints() -> None:
    fm, im = toy_pair()
    s0, pred = _feasible(fm, B=5, T1=7)
    sT = torch.randn(5, 29)
    rect = rectify(torch.randn_like(pred), s0, fm, im)
    assert rect.states.shape == (5, 7, 29)
    assert rect.actions.shape == (5, 7, 8)
    full = rect.full(s0, sT)
    assert full.shape == (5, 9, 29)
    assert torch.equal(full[:, 0], s0) and torch.equal(full[:, -1], sT)


def test_exact_pair_reproduces_a_feasible_prediction() -> None:
    fm, im = toy_pair()
    s0, pred = _feasible(fm, B=4, T1=10)
    rect = rectify(pred, s0, fm, im)
    target = pred.clone()
    target[..., _MGT] = torch.sigmoid(pred[..., _MGT])
    torch.testing.assert_close(rect.states, target, atol=1e-4, rtol=1e-4)


def test_infeasible_prediction_is_projected_onto_the_dynamics() -> None:
    fm, im = toy_pair()
    s0, pred = _feasible(fm, B=3, T1=6)
    noisy = pred + 0.1 * torch.randn(pred.shape, generator=torch.Generator().manual_seed(3))
    rect = rectify(noisy, s0, fm, im)
    # The rectified EE slots are always consistent with the rectified joints (feasible by construction).
    torch.testing.assert_close(rect.states[..., _EF], rect.states[..., _TH] @ fm.M.T.detach())


def test_fm_im_stay_frozen_and_gradient_options() -> None:
    fm, im = toy_pair()
    s0, pred = _feasible(fm, B=2, T1=4)
    pred = pred.clone().requires_grad_(True)
    detached = rectify(pred, s0, fm, im, stop_gradient=True)
    assert not detached.states.requires_grad
    live = rectify(pred, s0, fm, im, stop_gradient=False)
    live.states.sum().backward()
    assert pred.grad is not None and pred.grad.abs().sum() > 0
    assert fm.M.grad is None and im.M.grad is None
    assert fm.M.requires_grad and im.M.requires_grad  # restored afterwards
    assert fm.training and im.training
