"""Trajectory-model training phases (SPEC §5–6), trained by the one loop in :mod:`.loop`.

A variant trains in up to three phases, each cached separately by the pipeline:

- ``supervised``: ``L_s`` against resampled D3 ground truth + init/goal terms (TM4 pretraining, TM5);
- ``priors``: init/goal terms + geometric priors, no rectification (TM3 warm-up);
- ``rectify``: ``L_TM`` through the frozen FM/IM (+ ``rectify_prior_scale`` x priors).

Objectives and the resampling decision are documented in :mod:`neuroplan.training.tm_objectives`.
A phase holds out ``tm.val_fraction`` of D3's trajectories (seeded) and logs the same loss on them
every epoch, so over- and under-fitting show. Unlike the FM/IM, a phase keeps its *last* weights:
the next phase continues from where this one ended. Evaluation (the geometric metrics) is the
caller's ``eval_fn``: training does not import the evaluation layer.
"""

from __future__ import annotations

from pathlib import Path
from typing import Literal

import numpy as np
import torch
from torch import Tensor, nn

from neuroplan.config import TM_PHASES, SceneConfig, TMConfig, TrainConfig, VariantConfig
from neuroplan.data.tables import Trajectories
from neuroplan.errors import TrainingError
from neuroplan.models.tm import TrajectoryModel
from neuroplan.models.tm_inference import load_tm, save_tm, tm_model_config
from neuroplan.seeding import derive_seed
from neuroplan.training.fm_im import split_by_setup
from neuroplan.training.loop import EvalFn, LossFn, MetricsFn, fit
from neuroplan.training.tm_objectives import Rectifier, phase_loss, resample_all

Phase = Literal["supervised", "priors", "rectify"]


def new_tm(tm_cfg: TMConfig, variant: VariantConfig, d3: Trajectories | None = None) -> TrajectoryModel:
    """A freshly initialised TM (seeded by ``tm_cfg.seed``), normalisation fitted on ``d3``'s queries."""
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(tm_cfg.seed)
        model = TrajectoryModel.from_config(tm_model_config(tm_cfg, variant))
    if d3 is not None and len(d3) > 0:
        model.set_normalisation(*d3.endpoints())
    return model


def phase_train_config(tm_cfg: TMConfig, phase: str, epochs: int) -> TrainConfig:
    """The loop's settings for one phase; its seed (shuffling, split) is derived per phase."""
    return TrainConfig(
        lr=tm_cfg.lr,
        weight_decay=tm_cfg.weight_decay,
        batch_size=tm_cfg.batch_size,
        epochs=epochs,
        grad_clip=tm_cfg.grad_clip,
        val_fraction=tm_cfg.val_fraction,
        patience=0,
        seed=derive_seed(tm_cfg.seed, "tm", phase),
    )


def phase_arrays(phase: str, d3: Trajectories, n_timesteps: int) -> tuple[np.ndarray, ...]:
    """Row-aligned training arrays: ``(s0, sT)`` (N, 29) each, plus the resampled ground truth
    (N, T-1, 29) for the supervised phase. Non-finite values are a one-line TrainingError."""
    s0, sT = d3.endpoints()
    arrays: tuple[np.ndarray, ...] = (s0, sT)
    if phase == "supervised":
        arrays = (s0, sT, resample_all(d3.states, n_timesteps))
    for what, x in zip(("queries", "queries", "ground truth"), arrays, strict=False):
        if not np.isfinite(x).all():
            raise TrainingError(f"tm {phase}: D3 {what} contain non-finite values; regenerate D3")
    return arrays


def phase_loss_fn(
    phase: str,
    tm_cfg: TMConfig,
    variant: VariantConfig,
    fm: nn.Module | None,
    im: nn.Module | None,
    rectifier: Rectifier | None = None,
    contact: nn.Module | None = None,
) -> LossFn:
    """``loss_fn(model, (s0, sT[, gt]))`` for the loop."""

    def loss_fn(model: nn.Module, batch: tuple[Tensor, ...]) -> tuple[Tensor, dict[str, Tensor]]:
        s0, sT = batch[0], batch[1]
        gt = batch[2] if len(batch) > 2 else None
        return phase_loss(phase, model(s0, sT), s0, sT, tm_cfg, variant, gt, fm, im, rectifier, contact)

    return loss_fn


def _phase_metrics(phase: str, emit: MetricsFn, step_offset: int) -> MetricsFn:
    """Loop metrics -> ``tm/<phase>/<term>`` (validation: ``tm/<phase>/val_<term>``) at the global step."""

    def on_metrics(metrics: dict[str, float], epoch: int) -> None:
        out: dict[str, float] = {}
        for k, v in metrics.items():
            if k.startswith("train/"):
                out[f"tm/{phase}/{k.removeprefix('train/')}"] = v
            elif k.startswith("val/"):
                out[f"tm/{phase}/val_{k.removeprefix('val/')}"] = v
            elif "/" in k:
                out[k] = v  # already namespaced (the eval_fn's tm_eval/...)
            else:
                out[f"tm/{phase}/{k}"] = v
        emit(out, step_offset + epoch)

    return on_metrics


def _pass_through(
    phase: str, model: TrajectoryModel, eval_fn: EvalFn | None, on_metrics: MetricsFn | None, step: int
) -> dict:
    """A phase with no epochs: the model is unchanged (a rectify phase needs no FM/IM then); only
    the evaluation runs, so every phase reports its model's metrics."""
    evals = eval_fn(model, 0) if eval_fn is not None else {}
    if evals and on_metrics is not None:
        on_metrics(evals, step)
    return {
        "phase": phase,
        "epochs": 0,
        "loss_history": [],
        "val_history": [],
        "final_loss": float("nan"),
        "final_val_loss": float("nan"),
        "train_seconds": 0.0,
        "trajectories_per_s": float("nan"),
        "eval": {k.removeprefix("tm_eval/"): v for k, v in evals.items()},
    }


def fit_tm_phase(
    phase: Phase,
    model: TrajectoryModel,
    d3: Trajectories,
    fm: nn.Module | None,
    im: nn.Module | None,
    tm_cfg: TMConfig,
    variant: VariantConfig,
    epochs: int,
    eval_fn: EvalFn | None = None,
    on_metrics: MetricsFn | None = None,
    step_offset: int = 0,
    progress: bool = True,
    device: torch.device | str | None = None,
    rectifier: Rectifier | None = None,
    contact: nn.Module | None = None,
) -> dict:
    """Train ``model`` in place for ``epochs`` epochs of ``phase``; returns a JSON-friendly summary.

    Metrics go to ``on_metrics`` with step ``step_offset + epoch``: ``tm/<phase>/<term>`` and
    ``tm/<phase>/val_<term>`` every epoch (epoch 0: validation only), plus whatever ``eval_fn`` returns.
    ``device``: where to train (default: CUDA if available); the FM/IM are moved there too.
    ``rectifier``/``contact``: a joint-keeping rectification's target / the collision head that
    ``collision_head: contact`` or ``distance`` weighs (a contact or distance head).
    """
    if phase not in TM_PHASES:
        raise ValueError(f"unknown TM phase {phase!r}; use one of {', '.join(TM_PHASES)}")
    if (
        phase == "rectify"
        and epochs > 0
        and (fm is None or (im is None and variant.rectification == "recursive"))
    ):
        raise ValueError("the rectify phase needs the FM and IM")
    if phase == "rectify" and epochs > 0 and variant.rectification != "recursive" and rectifier is None:
        raise ValueError(f"rectification {variant.rectification} needs its rectifier")
    needs_contact = variant.collision_head != "fm" or variant.rectification.startswith("contact_")
    if phase == "rectify" and epochs > 0 and needs_contact and contact is None:
        raise ValueError(
            f"collision_head: {variant.collision_head} / rectification: {variant.rectification} "
            "needs its collision head (contact=)"
        )
    if epochs == 0:
        return _pass_through(phase, model, eval_fn, on_metrics, step_offset)
    cfg = phase_train_config(tm_cfg, phase, epochs)
    arrays = phase_arrays(phase, d3, tm_cfg.n_timesteps)
    tr, va = split_by_setup(np.asarray(d3.traj_id), cfg.val_fraction, cfg.seed)
    if device is not None:
        for m in (fm, im, contact):
            if m is not None:
                m.to(device)
    res = fit(
        model,
        phase_loss_fn(phase, tm_cfg, variant, fm, im, rectifier, contact),
        [x[tr] for x in arrays],
        [x[va] for x in arrays],
        cfg,
        on_metrics=_phase_metrics(phase, on_metrics or (lambda _m, _s: None), step_offset),
        device=device,
        progress=progress,
        name=f"tm {phase}",
        eval_fn=eval_fn,
        keep_best=tm_cfg.keep_best,
    )
    last = res.history[-1]
    evals = next((h for h in reversed(res.history) if any(k.startswith("tm_eval/") for k in h)), {})
    return {
        "phase": phase,
        "epochs": epochs,
        "loss_history": [h["train/loss"] for h in res.history[1:]],
        "val_history": [h["val/loss"] for h in res.history],
        "final_loss": last.get("train/loss", float("nan")),
        "final_val_loss": last["val/loss"],
        "train_seconds": res.train_seconds,
        "trajectories_per_s": res.samples_per_s,
        "n_train": len(tr),
        "n_val": len(va),
        "eval": {k.removeprefix("tm_eval/"): v for k, v in evals.items() if k.startswith("tm_eval/")},
    }


def train_tm_phase(
    phase: Phase,
    model_or_ckpt_in: TrajectoryModel | str | Path | None,
    d3: Trajectories,
    fm: nn.Module | None,
    im: nn.Module | None,
    tm_cfg: TMConfig,
    variant: VariantConfig,
    epochs: int,
    eval_fn: EvalFn | None,
    on_metrics: MetricsFn | None,
    out_path: str | Path | None,
    step_offset: int = 0,
    progress: bool = True,
    device: torch.device | str | None = None,
    scene: SceneConfig | None = None,
    run_hash: str = "",
    rectifier: Rectifier | None = None,
    contact: nn.Module | None = None,
) -> dict:
    """Run one training phase end to end and write the checkpoint to ``out_path`` (when given).

    The checkpoint records ``scene`` (required with ``out_path``: the scene of the training data)
    and ``run_hash`` (the run's params hash), so that planning can use the model's own scene.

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
    if out_path is not None and scene is None:
        raise TrainingError("train_tm_phase: writing a checkpoint needs the scene it was trained in (scene=)")
    summary = fit_tm_phase(
        phase, model, d3, fm, im, tm_cfg, variant, epochs, eval_fn, on_metrics, step_offset, progress, device,
        rectifier, contact,
    )  # fmt: skip
    if out_path is not None:
        extra = {"phase": phase, "epochs": epochs, "final_loss": summary["final_loss"]}
        save_tm(out_path, model, extra, scene=scene, run_hash=run_hash)
        summary["out_path"] = str(out_path)
    return summary


__all__ = ["fit_tm_phase", "new_tm", "phase_train_config", "train_tm_phase"]
