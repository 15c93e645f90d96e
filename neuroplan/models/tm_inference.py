"""Trajectory-model checkpoints and inference: what planning, evaluation and training share.

It lives below ``training`` so that planning and evaluation load and run a TM without importing the
training code (the layering is ``models -> training -> evaluation -> inference``; see
``docs/ARCHITECTURE.md``).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from neuroplan.config import SceneConfig, TMConfig, VariantConfig, build, params_hash, to_dict
from neuroplan.errors import ArtifactError
from neuroplan.models.checkpoint import first_difference, load_checkpoint, read_checkpoint, save_checkpoint
from neuroplan.models.tm import LINE_POINTS, TrajectoryModel

TM_KIND = "tm"
# Keys of a TM checkpoint's extras: the scene it was trained in (its FK, tool and cube sizes are
# what the model learnt) and the training run's params hash (provenance).
SCENE_KEY = "scene_config"
SCENE_HASH_KEY = "scene_hash"
PARAMS_HASH_KEY = "params_hash"


def tm_model_config(tm_cfg: TMConfig, variant: VariantConfig) -> dict[str, int]:
    """The constructor arguments of a variant's TM (what its checkpoint must match)."""
    encoding = variant.encoding(tm_cfg)
    line = {"obstacle_line": LINE_POINTS} if encoding == "line" else {}  # models/tm.py OPTIONAL_KEYS
    return {
        "n_gru": variant.n_gru,
        "d_gru": variant.d_gru,
        "d_shared": tm_cfg.d_shared,
        "n_timesteps": tm_cfg.n_timesteps,
        "obstacle_matrix": int(encoding == "matrix"),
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


def save_tm(
    path: str | Path,
    model: TrajectoryModel,
    extra: dict | None = None,
    *,
    scene: SceneConfig,
    run_hash: str = "",
) -> None:
    """Write ``model`` as a self-contained ``kind="tm"`` checkpoint that records ``scene`` (the scene
    it was trained in) and ``run_hash`` (the training run's params hash)."""
    meta = {SCENE_KEY: to_dict(scene), SCENE_HASH_KEY: params_hash(scene), PARAMS_HASH_KEY: run_hash}
    save_checkpoint(path, model, TM_KIND, model.config(), {**(extra or {}), **meta})


def tm_scene(path: str | Path, scene: SceneConfig | None = None) -> SceneConfig:
    """The scene to plan with the TM at ``path``: the one its checkpoint records.

    ``scene``: the caller's scene; must equal the recorded one (else a one-line ``ArtifactError``
    naming the first differing key). A checkpoint written before checkpoints recorded their scene
    needs ``scene`` (docs/DECISIONS.md).
    """
    path = Path(path)
    stored = read_checkpoint(path)["extra"].get(SCENE_KEY)
    if stored is None:
        if scene is None:
            raise ArtifactError(
                f"{path}: the checkpoint does not record the scene it was trained in (written before "
                "checkpoints did); pass that scene (Planner.load(..., scene=...); neuroplan plan --params)"
            )
        return scene
    if scene is not None:
        key = first_difference(stored, to_dict(scene))
        if key is not None:
            raise ArtifactError(
                f"{path}: the model was trained in a scene with {key}={stored.get(key)!r}, not "
                f"{to_dict(scene).get(key)!r}; plan in its own scene (leave the scene out, or use the "
                "params it was trained with)"
            )
    return build(SceneConfig, stored, "scene")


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


__all__ = ["TM_KIND", "load_tm", "plan", "save_tm", "tm_model_config", "tm_scene"]
