"""Geometric priors: ~0 on an evenly spaced straight path, positive on zig-zag / oscillating paths."""

from __future__ import annotations

import pytest
import torch

from neuroplan.config import PriorWeights
from neuroplan.training.priors import PRIOR_TERMS, ee_path_with_endpoints, geometric_prior_loss, prior_terms

CAP = 0.05


def straight(n: int = 12, step: float = 0.02) -> torch.Tensor:
    """(1, n, 3) evenly spaced straight path along a slanted direction."""
    d = torch.tensor([1.0, 2.0, -0.5])
    d = d / d.norm()
    return (torch.arange(n, dtype=torch.float64)[:, None] * step * d.double())[None]


def zigzag(n: int = 12) -> torch.Tensor:
    """(1, n, 3) irregular zig-zag: small forward steps, large alternating lateral swings."""
    pts = [[0.01 * k, (0.06 if k % 2 else 0.0) * (1 + 0.5 * (k % 3)), 0.0] for k in range(n)]
    return torch.tensor(pts, dtype=torch.float64)[None]


def oscillation(n: int = 12) -> torch.Tensor:
    """(1, n, 3) back and forth along the start->goal line, then a jump to the goal (exploitation)."""
    xs = [0.0] + [0.03 if k % 2 else 0.01 for k in range(1, n - 1)] + [0.3]
    return torch.tensor([[x, 0.0, 0.0] for x in xs], dtype=torch.float64)[None]


@pytest.mark.parametrize("name", PRIOR_TERMS)
def test_zero_on_straight_evenly_spaced(name: str) -> None:
    assert prior_terms(straight(), CAP)[name].item() == pytest.approx(0.0, abs=1e-4)


@pytest.mark.parametrize("name", PRIOR_TERMS)
def test_positive_on_zigzag_or_oscillation(name: str) -> None:
    path = zigzag() if name in ("spacing", "angle", "length", "backtrack") else straight(step=0.08)
    assert prior_terms(path, CAP)[name].item() > 1e-2
    if name != "step_cap":
        assert prior_terms(oscillation(), CAP)[name].item() > 1e-2


def test_step_cap_only_above_cap() -> None:
    assert prior_terms(straight(step=0.049), CAP)["step_cap"].item() == 0.0
    assert prior_terms(straight(step=0.1), CAP)["step_cap"].item() == pytest.approx(1.0, rel=1e-3)


def test_weights_scale_and_batch() -> None:
    path = torch.cat([zigzag(), oscillation()])  # (2, 12, 3)
    w = PriorWeights()
    total, terms = geometric_prior_loss(path, w)
    assert total.item() == pytest.approx(sum(t.item() for t in terms.values()), rel=1e-6)
    only_angle = PriorWeights(spacing=0, step_cap=0, angle=2.0, length=0, backtrack=0)
    total2, _ = geometric_prior_loss(path, only_angle, scale=0.5)
    assert total2.item() == pytest.approx(terms["angle"].item(), rel=1e-6)


def test_finite_gradients_with_stationary_points() -> None:
    pred = torch.zeros(2, 6, 3, requires_grad=True)  # the planner never moves
    ef0, efT = torch.zeros(2, 3), torch.ones(2, 3) * 0.2
    total, _ = geometric_prior_loss(ee_path_with_endpoints(pred, ef0, efT), PriorWeights())
    total.backward()
    assert torch.isfinite(total) and torch.isfinite(pred.grad).all()
