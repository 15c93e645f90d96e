"""Fit the distance head (:mod:`neuroplan.models.distance`) to PyBullet's robot-box distances.

Data: the contact head's configurations (:func:`neuroplan.training.contact.contact_configurations`:
straight and bent paths between D3's obstacle queries, no expert states), labelled with the exact
signed robot-box distance of the commanded configuration, capped at
:data:`~neuroplan.models.distance.DISTANCE_CAP_M`. Loss: Huber (scale 1 cm) between the capped
prediction and the capped label, so a far configuration only has to be predicted "far".
Validation holds out whole queries.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as nnf
from torch import Tensor, nn

from neuroplan.config import SceneConfig, TrainConfig, to_dict
from neuroplan.errors import TrainingError
from neuroplan.models.checkpoint import save_checkpoint
from neuroplan.models.distance import DISTANCE_CAP_M, DistanceHead
from neuroplan.sim.scene import Scene
from neuroplan.training.contact import placed_box_groups
from neuroplan.training.fm_im import split_by_setup
from neuroplan.training.loop import fit

HUBER_M = 0.01  # Huber transition (m): quadratic within 1 cm, linear beyond
DISTANCE_TRAIN = TrainConfig(lr=3e-3, epochs=20, patience=5, batch_size=512)


def label_distances(scene: Scene, s: np.ndarray, a: np.ndarray) -> np.ndarray:
    """(M,) PyBullet's signed robot-box distance (m) at ``θ + clip(Δθ, ±dq_max)``, capped at
    ``DISTANCE_CAP_M``; rows without an obstacle get the cap. One placement per box pose."""
    out = np.full(len(s), DISTANCE_CAP_M)
    for rows, theta in placed_box_groups(scene, s, a):
        out[rows] = [min(scene.obstacle_distance(q), DISTANCE_CAP_M) for q in theta]
    return out


def _loss(m: nn.Module, batch: tuple[Tensor, ...]) -> tuple[Tensor, dict[str, Tensor]]:
    bs, ba, bd = batch
    pred = m.distance(bs, ba).clamp_max(DISTANCE_CAP_M)
    loss = nnf.huber_loss(pred / HUBER_M, bd / HUBER_M)
    mae = (pred - bd).abs().mean()
    return loss, {"huber": loss.detach(), "mae_m": mae.detach()}


def train_distance_head(
    s: np.ndarray,
    a: np.ndarray,
    d: np.ndarray,
    query: np.ndarray,
    scene_cfg: SceneConfig,
    cfg: TrainConfig = DISTANCE_TRAIN,
    out_path: str | Path | None = None,
    progress: bool = True,
    cost: str = "soft",
) -> tuple[DistanceHead, dict]:
    """Fit a :class:`DistanceHead` to distances ``d`` (M,) of ``(s (M, 29), a (M, 8))``; whole
    queries (``query`` (M,)) are validation; ``cost``: the collision cost it gives a TM (its
    checkpoint records it; the fit does not depend on it). Returns the head (best validation
    weights) and a summary (validation mean absolute error overall and within 5 cm of the box)."""
    if len(s) == 0:
        raise TrainingError("distance head: no obstacle queries to generate configurations from")
    tr, va = split_by_setup(np.asarray(query), cfg.val_fraction, cfg.seed)
    head = DistanceHead(scene_cfg, cost)
    df = np.asarray(d, dtype=np.float64)
    res = fit(
        head, _loss, (s[tr], a[tr], df[tr]), (s[va], a[va], df[va]), cfg,
        progress=progress, name="distance",
    )  # fmt: skip
    head = head.cpu().eval()
    with torch.no_grad():
        pred = head.distance(torch.as_tensor(s[va]).float(), torch.as_tensor(a[va]).float())
    err = np.abs(pred.clamp_max(DISTANCE_CAP_M).double().numpy() - df[va])
    near = df[va] < 0.05
    summary = {
        "n_train": len(tr),
        "n_val": len(va),
        "best_val_loss": res.best_val_loss,
        "best_epoch": res.best_epoch,
        "val_mae_m": float(err.mean()),
        "val_mae_near_m": float(err[near].mean()) if near.any() else float("nan"),
        "radius_shift_m": float((head.radius - DistanceHead(scene_cfg).radius).mean().detach()),
    }
    if out_path is not None:
        save_checkpoint(out_path, head, "distance", {"scene": to_dict(scene_cfg), "cost": cost}, summary)
    return head, summary


__all__ = ["DISTANCE_TRAIN", "HUBER_M", "label_distances", "train_distance_head"]
