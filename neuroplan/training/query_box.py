"""The collision term reads the *query's* box at every step of a path, not the TM's own box slots.

Why (found 2026-12-25): a TM predicts all 29 state slots, the obstacle's included, and until then
its collision term ``L_col`` (:func:`neuroplan.training.tm_objectives.collision_loss`) scored each
predicted state with the box that state carries. Nothing in rectification anchors those slots (the
rectified target copies them from the prediction), so the TM lowered ``L_col`` by moving the box in
its own predictions: TM6 and TM6A moved it by 8.8 cm on average (up to 1 m; TM1 and TM5A, without
the term, by 0.2-0.4 mm), and a supervised TM rectified with the distance head's term collided in
95.5 % of `anywhere` setups after 10 epochs. ``collision_loss`` now scores a path ``(B, T, 29)``
against the box of its first state (``s_0``, the query's own box, which the TM does not predict),
so the only way to lower the term is to move the robot.
"""

from __future__ import annotations

import torch
from torch import Tensor

from neuroplan.codec import OBSTACLE_SLICE


def with_query_box(s: Tensor) -> Tensor:
    """``s`` (B, T, 29) with every step's obstacle slots replaced by step 0's (out of place);
    (N, 29) rows are returned as they are (each row is its own query)."""
    if s.dim() < 3:
        return s
    box = s[:, :1, OBSTACLE_SLICE].expand(-1, s.shape[1], -1)
    return torch.cat([s[..., : OBSTACLE_SLICE.start], box, s[..., OBSTACLE_SLICE.stop :]], dim=-1)


__all__ = ["with_query_box"]
