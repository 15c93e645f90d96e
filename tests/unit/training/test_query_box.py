"""The collision term reads the query's box (step 0's) along a path, so a TM cannot lower it by
moving the box in its own predicted states."""

from __future__ import annotations

import torch
from torch import nn

from neuroplan.codec import OBSTACLE_SLICE, STATE
from neuroplan.training.query_box import with_query_box
from neuroplan.training.tm_objectives import collision_loss

_OX = STATE["o_xyz"].slice


class BoxX(nn.Module):
    """Toy head: the logit is the state's box x coordinate (so it sees only the box slots)."""

    def __init__(self) -> None:
        super().__init__()
        self.unused = nn.Parameter(torch.zeros(()))  # frozen() reads a parameter

    def collision_logit(self, s: torch.Tensor, a: torch.Tensor) -> torch.Tensor:
        return s[..., _OX.start] + 0.0 * a[..., 0]


def _path(b: int = 2, t: int = 5) -> torch.Tensor:
    s = torch.randn(b, t, 29)
    s[..., OBSTACLE_SLICE] = torch.arange(t, dtype=torch.float32)[None, :, None]  # each step its own box
    return s


def test_every_step_reads_step_zeros_box_and_nothing_else_changes() -> None:
    s = _path()
    out = with_query_box(s)
    assert torch.equal(out[..., OBSTACLE_SLICE], torch.zeros_like(out[..., OBSTACLE_SLICE]))
    keep = torch.ones(29, dtype=torch.bool)
    keep[OBSTACLE_SLICE] = False
    assert torch.equal(out[..., keep], s[..., keep])
    rows = s[:, 0]  # (B, 29): each row is its own query
    assert torch.equal(with_query_box(rows), rows)


def test_the_collision_term_has_no_gradient_through_predicted_box_slots() -> None:
    """With a head that sees only the box, L_col is the query's box value whatever the TM predicts."""
    s0, sT = torch.zeros(3, 29), torch.zeros(3, 29)
    s0[:, _OX.start] = 0.3
    pred = torch.zeros(3, 4, 29)
    pred[..., _OX.start] = -5.0  # the TM "moves the box" out of the way
    pred.requires_grad_(True)
    loss = collision_loss(pred, s0, sT, BoxX())
    loss.backward()
    assert torch.isclose(loss, torch.sigmoid(torch.tensor(0.3)))
    assert pred.grad is None or torch.count_nonzero(pred.grad) == 0
