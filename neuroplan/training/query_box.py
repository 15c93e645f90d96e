"""A collision head that reads the *query's* box at every step of a path, not the TM's own box slots.

Why (found 2026-12-25): a TM predicts all 29 state slots, the obstacle's included, and its collision
term ``L_col`` (:func:`neuroplan.training.tm_objectives.collision_loss`) scores each predicted state
with the box that state carries. Nothing in rectification anchors those slots (the rectified
target copies them from the prediction), so the TM can lower ``L_col`` by moving the box in its own
predictions: the pipeline's TM6 and TM6A move it by 8.8 cm on average (up to 1 m; TM1 and TM5A,
without the term, by 0.2-0.4 mm), and a supervised TM rectified with the distance head's term
collided in 95.5 % of `anywhere` setups after 10 epochs. Wrapped in :class:`QueryBox`, a head
scores a path ``(B, T, 29)`` against the box of its first state (``s_0``, the query's own box, which
the TM does not predict), so the only way to lower the term is to move the robot.
"""

from __future__ import annotations

import torch
from torch import Tensor, nn

from neuroplan.codec import OBSTACLE_SLICE


def with_query_box(s: Tensor) -> Tensor:
    """``s`` (B, T, 29) with every step's obstacle slots replaced by step 0's (out of place);
    (N, 29) rows are returned as they are (each row is its own query)."""
    if s.dim() < 3:
        return s
    box = s[:, :1, OBSTACLE_SLICE].expand(-1, s.shape[1], -1)
    return torch.cat([s[..., : OBSTACLE_SLICE.start], box, s[..., OBSTACLE_SLICE.stop :]], dim=-1)


class QueryBox(nn.Module):
    """``collision_logit(s, a)`` of ``head`` with :func:`with_query_box` applied to ``s``."""

    def __init__(self, head: nn.Module) -> None:
        super().__init__()
        self.head = head
        self.kind = f"{getattr(head, 'kind', type(head).__name__)}+query_box"

    def collision_logit(self, s: Tensor, a: Tensor) -> Tensor:  # (B, T, 29), (B, T, 8) -> (B, T)
        return self.head.collision_logit(with_query_box(s), a)

    def forward(self, s: Tensor, a: Tensor) -> Tensor:
        return self.collision_logit(s, a)


__all__ = ["QueryBox", "with_query_box"]
