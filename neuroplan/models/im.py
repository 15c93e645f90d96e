"""Inverse model ``IM(s_t, s'_{t+1}) -> a_t = (dtheta, dmgt)`` (SPEC §5).

Input features: ``s_t`` (29), the reduced next state ``s'_{t+1}`` (21) and their difference
``s'_{t+1} - reduce(s_t)`` (21). The difference is a fixed linear function of the 50 inputs, so the
information is exactly the paper's; it is added because after normalisation by the *dataset*
spread (decimetres) a one-step EE move (millimetres) is a tiny signal, while normalised by its own
spread it is O(1) -- and the IM's job is to read that move.

Output: the MLP predicts the action in units of its training std; ``forward`` returns it de-normalised
(rad, magnet command), so ``action_loss`` works in physical units as in the paper.
"""

from __future__ import annotations

import numpy as np
import torch
from torch import Tensor, nn

from neuroplan.codec import ACTION_DIM, REDUCED_DIM, REDUCED_INDEX, STATE_DIM
from neuroplan.config import IMConfig
from neuroplan.models.normalization import INPUT_STD_FLOOR, RESIDUAL_STD_FLOOR, Normalizer, mlp

IM_FEATURES = STATE_DIM + 2 * REDUCED_DIM  # 71


def im_features(s: Tensor, s_next_reduced: Tensor, reduced_index: Tensor | None = None) -> Tensor:
    """Un-normalised IM input. # (N, 29), (N, 21) -> (N, 71)"""
    idx = reduced_index if reduced_index is not None else torch.as_tensor(REDUCED_INDEX, device=s.device)
    return torch.cat([s, s_next_reduced, s_next_reduced - s.index_select(-1, idx)], dim=-1)


class InverseModel(nn.Module):
    """``forward(s (B,29), s_next_reduced (B,21)) -> (B,8)`` action in physical units."""

    kind = "im"

    def __init__(self, cfg: IMConfig) -> None:
        super().__init__()
        self.cfg = cfg
        self.in_norm = Normalizer(IM_FEATURES)
        self.out_norm = Normalizer(ACTION_DIM)
        self.body, d = mlp(IM_FEATURES, cfg.hidden, cfg.activation)
        self.out = nn.Linear(d, ACTION_DIM)
        # Zero init: the untrained model predicts the mean action instead of noise.
        nn.init.zeros_(self.out.weight)
        nn.init.zeros_(self.out.bias)
        # kept on the model's device, so forward does no host-to-device copy
        self.register_buffer("_reduced_index", torch.as_tensor(REDUCED_INDEX), persistent=False)

    @torch.no_grad()
    def fit_normalization(self, s: np.ndarray, s_next_reduced: np.ndarray, a: np.ndarray) -> InverseModel:
        """Set input/output statistics from the training split: (N,29), (N,21), (N,8)."""
        feats = im_features(
            torch.as_tensor(np.asarray(s, np.float64)),
            torch.as_tensor(np.asarray(s_next_reduced, np.float64)),
        )
        self.in_norm.fit(feats, INPUT_STD_FLOOR)
        self.out_norm.fit(np.asarray(a, np.float64), RESIDUAL_STD_FLOOR)
        return self

    def forward(self, s: Tensor, s_next_reduced: Tensor) -> Tensor:  # (..., 29), (..., 21) -> (..., 8)
        lead = s.shape[:-1]
        x = im_features(
            s.reshape(-1, STATE_DIM), s_next_reduced.reshape(-1, REDUCED_DIM), self._reduced_index
        )
        x = self.in_norm(x)  # (N, 71)
        y = self.out_norm.inverse(self.out(self.body(x)))  # (N, 8)
        return y.reshape(*lead, ACTION_DIM)
