"""Trajectory-model training phases and inference (SPEC §5–6).

A variant trains in up to three phases, each cached separately by the pipeline:

- ``supervised``: ``L_s`` against resampled D3 ground truth + init/goal terms (TM4 pretraining, TM5);
- ``priors``: init/goal terms + geometric priors, no rectification (TM3 warm-up);
- ``rectify``: ``L_TM`` through the frozen FM/IM (+ ``rectify_prior_scale`` x priors).

Objectives and the resampling decision are documented in :mod:`neuroplan.training.tm_objectives`.
:func:`train_tm_phase` takes a model or a checkpoint path (or nothing: a fresh, seeded model whose input
normalisation is fitted on D3's queries), trains, evaluates the geometric metrics (SPEC §7.2) every
``eval_every`` epochs and at the end through ``on_metrics``, and writes a ``kind="tm"`` checkpoint.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from pathlib import Path
from typing import Literal

import numpy as np
import torch
from rich.progress import Progress

from neuroplan.config import TMConfig, VariantConfig
from neuroplan.data.tables import Trajectories
from neuroplan.errors import TrainingError
from neuroplan.evaluation.geometric import geometric_metrics
from neuroplan.models.checkpoint import load_checkpoint, save_checkpoint
from neuroplan.models.tm import TrajectoryModel
from neuroplan.training.tm_objectives import phase_loss, resample_all

Phase = Literal["supervised", "priors", "rectify"]
PHASES: tuple[str, ...] = ("supervised", "priors", "rectify")
MetricsCallback = Callable[[dict[str, float], int], None]
TM_KIND = "tm"


def new_tm(tm_cfg: TMConfig, variant: VariantConfig, d3: Trajectories | None = None) -> TrajectoryModel:
    """A freshly initialised TM (seeded by ``tm_cfg.seed``), normalisation fitted on ``d3``'s queries."""
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(tm_cfg.seed)
        model = TrajectoryModel(variant.n_gru, variant.d_gru, tm_cfg.d_shared, tm_cfg.n_timesteps)
    if d3 is not None and len(d3) > 0:
        model.set_normalisation(*d3.endpoints())
    return model


def load_tm(
    path: str | Path, tm_cfg: TMConfig | None = None, variant: VariantConfig | None = None
) -> TrajectoryModel:
    """Load a ``kind="tm"`` checkpoint; with configs given, a size mismatch is an ``ArtifactError``."""
    expected = None
    if tm_cfg is not None and variant is not None:
        expected = _model_cfg(tm_cfg, variant)
    model = load_checkpoint(path, TM_KIND, expected, build=TrajectoryModel.from_config)
    assert isinstance(model, TrajectoryModel)
    return model


def save_tm(path: str | Path, model: TrajectoryModel, extra: dict | None = None) -> None:
    """Write ``model`` as a self-contained ``kind="tm"`` checkpoint."""
    save_checkpoint(path, model, TM_KIND, model.config(), extra or {})


def _model_cfg(tm_cfg: TMConfig, variant: VariantConfig) -> dict[str, int]:
    return {
        "n_gru": variant.n_gru,
        "d_gru": variant.d_gru,
        "d_shared": tm_cfg.d_shared,
        "n_timesteps": tm_cfg.n_timesteps,
    }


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


def evaluate_tm(model: TrajectoryModel, eval_set: Trajectories, n_queries: int) -> dict[str, float]:
    """Geometric metrics (SPEC §7.2) of ``model``'s plans for the first ``n_queries`` of ``eval_set``."""
    sub = eval_set.subset(np.arange(min(n_queries, len(eval_set))))
    s0, sT = sub.endpoints()
    pred = plan(model, s0, sT)
    return geometric_metrics(pred, s0, sT)


def fit_tm_phase(
    phase: Phase,
    model: TrajectoryModel,
    d3: Trajectories,
    fm: torch.nn.Module | None,
    im: torch.nn.Module | None,
    tm_cfg: TMConfig,
    variant: VariantConfig,
    epochs: int,
    eval_set: Trajectories | None = None,
    on_metrics: MetricsCallback | None = None,
    step_offset: int = 0,
    progress: bool = True,
    device: torch.device | str | None = None,
) -> dict:
    """Train ``model`` in place for ``epochs`` epochs of ``phase``; returns a JSON-friendly summary.

    Metrics go to ``on_metrics`` with step ``step_offset + epoch`` (1-based): ``tm/<phase>/<term>`` every
    epoch, ``tm_eval/<setup>/<metric>`` every ``eval_every`` epochs and after the last one.
    ``device``: where to train (default: where ``model`` is); the model and the FM/IM are moved there.
    """
    if phase not in PHASES:
        raise ValueError(f"unknown TM phase {phase!r}; use one of {', '.join(PHASES)}")
    if phase == "rectify" and epochs > 0 and (fm is None or im is None):
        raise ValueError("the rectify phase needs the FM and IM")
    emit = on_metrics or (lambda metrics, step: None)
    if device is not None:
        for m in (model, fm, im):
            if m is not None:
                m.to(device)
    dev = model.in_norm.mean.device
    dtype = model.in_norm.mean.dtype
    s0_np, sT_np = d3.endpoints()
    s0 = torch.as_tensor(s0_np, dtype=dtype, device=dev)  # (N, 29)
    sT = torch.as_tensor(sT_np, dtype=dtype, device=dev)
    gt = None
    if phase == "supervised":
        gt = torch.as_tensor(
            resample_all(d3.states, tm_cfg.n_timesteps), dtype=dtype, device=dev
        )  # (N, T-1, 29)
    if not (torch.isfinite(s0).all() and torch.isfinite(sT).all()):
        raise TrainingError(f"tm {phase}: D3 queries contain non-finite values")
    opt = torch.optim.AdamW(model.parameters(), lr=tm_cfg.lr, weight_decay=tm_cfg.weight_decay)
    # One generator per phase so a phase's shuffling does not depend on what ran before it.
    gen = torch.Generator().manual_seed(tm_cfg.seed * 10 + PHASES.index(phase))
    n = len(s0)
    history: list[float] = []
    evals: dict[str, float] = {}
    t_train = 0.0
    model.train()
    with Progress(disable=not progress, transient=True) as bar:
        task = bar.add_task(f"TM {phase}", total=epochs * math.ceil(n / tm_cfg.batch_size))
        for epoch in range(1, epochs + 1):
            t0 = time.perf_counter()
            perm = torch.randperm(n, generator=gen).to(dev)
            sums: dict[str, float] = {}
            n_batches = 0
            for b, start in enumerate(range(0, n, tm_cfg.batch_size)):
                idx = perm[start : start + tm_cfg.batch_size]
                pred = model(s0[idx], sT[idx])  # (B, T-1, 29)
                loss, logs = phase_loss(
                    phase, pred, s0[idx], sT[idx], tm_cfg, variant, None if gt is None else gt[idx], fm, im
                )
                if not torch.isfinite(loss):
                    raise TrainingError(
                        f"tm {phase}: non-finite loss at epoch {epoch} batch {b}; lower tm.lr"
                    )
                opt.zero_grad(set_to_none=True)
                loss.backward()
                torch.nn.utils.clip_grad_norm_(model.parameters(), tm_cfg.grad_clip)
                opt.step()
                for k, v in logs.items():
                    sums[k] = sums.get(k, 0.0) + v
                n_batches += 1
                bar.advance(task)
            t_train += time.perf_counter() - t0
            means = {k: v / max(n_batches, 1) for k, v in sums.items()}
            history.append(means["loss"])
            emit({f"tm/{phase}/{k}": v for k, v in means.items()}, step_offset + epoch)
            if eval_set is not None and len(eval_set) and (epoch % tm_cfg.eval_every == 0 or epoch == epochs):
                evals = evaluate_tm(model, eval_set, tm_cfg.eval_queries)
                emit({f"tm_eval/{k}": v for k, v in evals.items()}, step_offset + epoch)
    if epochs == 0 and eval_set is not None and len(eval_set):
        evals = evaluate_tm(model, eval_set, tm_cfg.eval_queries)
        emit({f"tm_eval/{k}": v for k, v in evals.items()}, step_offset)
    return {
        "phase": phase,
        "epochs": epochs,
        "loss_history": history,
        "final_loss": history[-1] if history else float("nan"),
        "train_seconds": t_train,
        "trajectories_per_s": (epochs * n / t_train) if t_train > 0 else float("nan"),
        "eval": evals,
    }


def train_tm_phase(
    phase: Phase,
    model_or_ckpt_in: TrajectoryModel | str | Path | None,
    d3: Trajectories,
    fm: torch.nn.Module | None,
    im: torch.nn.Module | None,
    tm_cfg: TMConfig,
    variant: VariantConfig,
    epochs: int,
    eval_set: Trajectories | None,
    on_metrics: MetricsCallback | None,
    out_path: str | Path | None,
    step_offset: int = 0,
    progress: bool = True,
    device: torch.device | str | None = None,
) -> dict:
    """Run one training phase end to end and write the checkpoint to ``out_path`` (when given).

    ``model_or_ckpt_in``: a model (trained in place), a checkpoint path, or ``None`` for a fresh model.
    With ``epochs == 0`` the input passes through unchanged (a fresh model if there is none), so every
    phase always produces a checkpoint the next phase can read.
    """
    if isinstance(model_or_ckpt_in, TrajectoryModel):
        model = model_or_ckpt_in
    elif model_or_ckpt_in is None:
        model = new_tm(tm_cfg, variant, d3)
    else:
        model = load_tm(model_or_ckpt_in, tm_cfg, variant)
    summary = fit_tm_phase(
        phase, model, d3, fm, im, tm_cfg, variant, epochs, eval_set, on_metrics, step_offset, progress, device
    )
    if out_path is not None:
        extra = {"phase": phase, "epochs": epochs, "final_loss": summary["final_loss"]}
        save_tm(out_path, model, extra)
        summary["out_path"] = str(out_path)
    return summary


__all__ = [
    "PHASES",
    "TM_KIND",
    "evaluate_tm",
    "fit_tm_phase",
    "load_tm",
    "new_tm",
    "plan",
    "save_tm",
    "train_tm_phase",
]
