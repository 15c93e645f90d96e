"""Trajectory-model checkpoints and inference: what planning, evaluation and training share.

It lives below ``training`` so that planning and evaluation load and run a TM without importing the
training code (the layering is ``models -> training -> evaluation -> inference``; see
``docs/ARCHITECTURE.md``).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from neuroplan.config import TMConfig, VariantConfig
from neuroplan.models.checkpoint import load_checkpoint, save_checkpoint
from neuroplan.models.tm import LINE_POINTS, TrajectoryModel

TM_KIND = "tm"


def tm_model_config(tm_cfg: TMConfig, variant: VariantConfig) -> dict[str, int]:
    """The constructor arguments of a variant's TM (what its checkpoint must match)."""
    line = (
        {"obstacle_line": LINE_POINTS} if tm_cfg.obstacle_input == "line" else {}
    )  # models/tm.py OPTIONAL_KEYS
    return {
        "n_gru": variant.n_gru,
        "d_gru": variant.d_gru,
        "d_shared": tm_cfg.d_shared,
        "n_timesteps": tm_cfg.n_timesteps,
        "obstacle_matrix": int(tm_cfg.obstacle_input == "matrix"),
        "plain_output": int(tm_cfg.output == "plain"),
        **line,
    }


def load_tm(
    path: str | Path,
    tm_cfg: TMConfig | None = None,
    variant: VariantConfig | None = None,
    device: torch.device | str | None = None,
) -> TrajectoryModel:
    """Load a ``kind="tm"`` checkpoint onto ``device`` (default CPU); with configs given, a size
    mismatch is an ``ArtifactError``."""
    expected = tm_model_config(tm_cfg, variant) if tm_cfg is not None and variant is not None else None
    model = load_checkpoint(path, TM_KIND, expected, build=TrajectoryModel.from_config)
    assert isinstance(model, TrajectoryModel)
    return model.to(device) if device is not None else model


def save_tm(path: str | Path, model: TrajectoryModel, extra: dict | None = None) -> None:
    """Write ``model`` as a self-contained ``kind="tm"`` checkpoint."""
    save_checkpoint(path, model, TM_KIND, model.config(), extra or {})


@torch.no_grad()
def plan(
    model: TrajectoryModel, s0: np.ndarray | torch.Tensor, sT: np.ndarray | torch.Tensor
) -> np.ndarray | torch.Tensor:
    """Plan ``(B, T-1, 29)`` intermediate states for queries ``s0``, ``sT`` (B, 29); mgt as probability.

    Returns numpy when given numpy, else a tensor. Runs in eval mode and restores the training flag.
    """
    as_numpy = isinstance(s0, np.ndarray)
    dtype, dev = model.in_norm.mean.dtype, model.in_norm.mean.device
    s0_t = torch.as_tensor(s0, dtype=dtype, device=dev)
    sT_t = torch.as_tensor(sT, dtype=dtype, device=dev)
    was_training = model.training
    model.eval()
    try:
        out = model.predict_states(s0_t, sT_t)
    finally:
        model.train(was_training)
    return out.cpu().numpy().astype(np.float64) if as_numpy else out


__all__ = ["TM_KIND", "load_tm", "plan", "save_tm", "tm_model_config"]
