"""Feature scaling stored inside a model (so checkpoints are self-contained) and shared MLP parts.

Statistics are computed once from the training split (float64, then cast to float32) and live in
persistent buffers, so ``state_dict()`` -- and therefore every checkpoint -- carries them.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import torch
from torch import Tensor, nn

# Inputs: no physical input of this project (rad, m, quaternion components, 0/1 flags) carries
# information below 1e-2 *across a whole dataset* unless it is constant; flooring there keeps a
# constant training column (e.g. mgt all 0 in a tiny set) from blowing up an unseen value.
INPUT_STD_FLOOR = 1e-2
# Output residuals: a static head (obstacle pose) has std 0; the floor is the size of one output unit
# then, small enough that an untrained head cannot move a static component visibly.
RESIDUAL_STD_FLOOR = 1e-4

ACTIVATIONS: dict[str, type[nn.Module]] = {"tanh": nn.Tanh, "relu": nn.ReLU, "gelu": nn.GELU}


def make_activation(name: str) -> nn.Module:
    """A fresh activation module for ``name`` (one of :data:`ACTIVATIONS`)."""
    try:
        return ACTIVATIONS[name]()
    except KeyError:
        raise ValueError(f"unknown activation {name!r}; use one of {', '.join(ACTIVATIONS)}") from None


def mlp(in_dim: int, widths: Sequence[int], activation: str) -> tuple[nn.Sequential, int]:
    """Hidden stack ``Linear -> act`` per width; returns the module and its output width."""
    layers: list[nn.Module] = []
    d = in_dim
    for w in widths:
        layers += [nn.Linear(d, int(w)), make_activation(activation)]
        d = int(w)
    return nn.Sequential(*layers), d


def moments(x: np.ndarray | Tensor, floor: float) -> tuple[Tensor, Tensor]:
    """Per-column mean and floored std of ``x`` (N, D) -> two (D,) float32 tensors.

    Computed in float64 so that 500k-row datasets do not lose precision.
    """
    x64 = torch.as_tensor(np.asarray(x, dtype=np.float64))  # (N, D)
    if x64.ndim != 2 or x64.shape[0] == 0:
        raise ValueError(f"moments need a non-empty (N, D) array, got shape {tuple(x64.shape)}")
    mean = x64.mean(dim=0)
    std = x64.std(dim=0, unbiased=False).clamp_min(floor)
    return mean.float(), std.float()


class Normalizer(nn.Module):
    """``(x - mean) / std`` with the statistics in persistent buffers. # (..., D) -> (..., D)"""

    mean: Tensor
    std: Tensor

    def __init__(self, dim: int) -> None:
        super().__init__()
        # Identity until fitted; loading a checkpoint overwrites both buffers.
        self.register_buffer("mean", torch.zeros(dim))
        self.register_buffer("std", torch.ones(dim))

    def set_stats(self, mean: Tensor, std: Tensor) -> None:
        """Copy (D,) statistics into the buffers (keeps device and dtype)."""
        if mean.shape != self.mean.shape or std.shape != self.std.shape:
            raise ValueError(f"stats of shape {tuple(mean.shape)} do not fit dimension {self.mean.shape[0]}")
        if not (torch.isfinite(mean).all() and torch.isfinite(std).all() and (std > 0).all()):
            raise ValueError("normalisation statistics must be finite with std > 0")
        self.mean.copy_(mean)
        self.std.copy_(std)

    def fit(self, x: np.ndarray | Tensor, floor: float = INPUT_STD_FLOOR) -> Normalizer:
        """Set the statistics from data ``x`` (N, D)."""
        self.set_stats(*moments(x, floor))
        return self

    def forward(self, x: Tensor) -> Tensor:  # (..., D) -> (..., D)
        return (x - self.mean) / self.std

    def inverse(self, z: Tensor) -> Tensor:  # (..., D) -> (..., D)
        return z * self.std + self.mean
