"""The one minibatch trainer: the FM, the IM and every TM phase train through :func:`fit`.

- AdamW, gradient-norm clipping, seeded shuffling (``torch.Generator``), whole dataset on the device
  (the tables are small: 500k x 66 float32 is 130 MB) so batches are index gathers, no DataLoader.
- Epoch 0 is an evaluation of the untrained model; its checkpoint is written first, so a checkpoint
  is on disk before any step can go wrong. After that only improvements of the validation loss are
  checkpointed ("best"), and the model returned holds the best weights.
- Early stopping after ``patience`` epochs without improvement (0 = off). With ``keep_best=False``
  (the TM phases: a later phase starts from where this one ended) the last weights are kept instead.
- ``eval_fn(model, epoch)`` adds metrics of its own after an epoch (the TM's geometric metrics).
- A non-finite loss or gradient norm stops training with a one-line TrainingError; the best
  checkpoint already written stays as it is and the in-memory model is reset to it.
- Metrics per epoch go to ``on_metrics(metrics, epoch)``: ``train/loss``, ``val/loss``,
  ``train/<head>``, ``val/<head>``, ``lr``, ``grad_norm``, ``epoch_s``, ``samples_per_s``.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np
import torch
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn
from torch import Tensor, nn

from neuroplan.config import TrainConfig
from neuroplan.errors import TrainingError

# loss_fn(model, batch tensors) -> (scalar loss, {head: scalar}); the batch is the row-aligned arrays.
LossFn = Callable[[nn.Module, tuple[Tensor, ...]], tuple[Tensor, dict[str, Tensor]]]
MetricsFn = Callable[[dict[str, float], int], None]
CheckpointFn = Callable[[nn.Module, dict[str, float]], None]
# eval_fn(model, epoch) -> extra metrics for that epoch ({} when it has nothing to add).
EvalFn = Callable[[nn.Module, int], dict[str, float]]

EVAL_BATCH = 8192  # validation needs no gradients, so larger batches are free


@dataclass
class FitResult:
    """What :func:`fit` reports; ``history[i]`` holds the metrics of epoch ``i`` (0 = untrained)."""

    best_val_loss: float
    best_epoch: int
    epochs_run: int
    stopped_early: bool
    train_seconds: float
    samples_per_s: float
    best_metrics: dict[str, float] = field(default_factory=dict)
    history: list[dict[str, float]] = field(default_factory=list)


def default_device() -> torch.device:
    """CUDA when available, else CPU."""
    return torch.device("cuda" if torch.cuda.is_available() else "cpu")


def _to_device(arrays: Sequence[np.ndarray | Tensor], device: torch.device) -> tuple[Tensor, ...]:
    out = tuple(torch.as_tensor(np.asarray(x) if not isinstance(x, Tensor) else x) for x in arrays)
    out = tuple((t.float() if t.is_floating_point() else t).to(device) for t in out)
    n = {len(t) for t in out}
    if len(n) != 1:
        raise ValueError(f"arrays must have the same number of rows, got {sorted(n)}")
    return out


@torch.no_grad()
def evaluate(
    model: nn.Module, loss_fn: LossFn, arrays: tuple[Tensor, ...], batch_size: int = EVAL_BATCH
) -> dict[str, float]:
    """Row-weighted mean loss and per-head losses over ``arrays`` (no gradients, eval mode)."""
    was_training = model.training
    model.eval()
    n = len(arrays[0])
    sums: dict[str, Tensor] = {}
    for i in range(0, n, batch_size):
        batch = tuple(t[i : i + batch_size] for t in arrays)
        loss, heads = loss_fn(model, batch)
        w = len(batch[0])
        for k, v in {"loss": loss, **heads}.items():
            sums[k] = sums.get(k, 0.0) + v.detach() * w
    model.train(was_training)
    return {k: float(v) / max(n, 1) for k, v in sums.items()}


def _progress(enabled: bool) -> Progress:
    return Progress(
        TextColumn("{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
        TextColumn("{task.fields[info]}"),
        transient=True,
        disable=not enabled,
    )


def fit(
    model: nn.Module,
    loss_fn: LossFn,
    train_arrays: Sequence[np.ndarray | Tensor],
    val_arrays: Sequence[np.ndarray | Tensor],
    cfg: TrainConfig,
    on_metrics: MetricsFn | None = None,
    checkpoint_fn: CheckpointFn | None = None,
    device: torch.device | str | None = None,
    progress: bool = True,
    name: str = "model",
    eval_fn: EvalFn | None = None,
    keep_best: bool = True,
) -> FitResult:
    """Train ``model`` in place (it ends holding the best-validation weights) and report.

    Args:
        model: initialised model (normalisation statistics already fitted).
        loss_fn: ``loss_fn(model, batch)`` with ``batch`` the row slices of the arrays, as float32
            tensors on ``device`` (integer arrays keep their dtype).
        train_arrays / val_arrays: row-aligned arrays, e.g. ``(s, a, s_next)``.
        cfg: optimisation settings (lr, weight_decay, batch_size, epochs, grad_clip, patience, seed).
        on_metrics: per-epoch metrics callback (step = epoch, 0 = before training).
        checkpoint_fn: ``checkpoint_fn(model, {"epoch", "val_loss"})`` on every new best epoch.
        name: used in progress and error messages ("fm", "im", "tm supervised").
        eval_fn: extra metrics after epoch 0 and every epoch (merged into that epoch's metrics).
        keep_best: end with the best-validation weights (else the last epoch's).
    """
    device = torch.device(device) if device is not None else default_device()
    model.to(device)
    train = _to_device(train_arrays, device)
    val = _to_device(val_arrays, device)
    n_train = len(train[0])
    if n_train == 0 or len(val[0]) == 0:
        raise TrainingError(
            f"{name}: empty {'training' if n_train == 0 else 'validation'} split; "
            "use more data or a larger train.val_fraction"
        )
    opt = torch.optim.AdamW(model.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
    gen = torch.Generator().manual_seed(cfg.seed)  # CPU generator: same order on CPU and CUDA
    bs = int(cfg.batch_size)
    n_batches = math.ceil(n_train / bs)

    def emit(metrics: dict[str, float], epoch: int) -> None:
        if on_metrics is not None:
            on_metrics(metrics, epoch)

    val0 = evaluate(model, loss_fn, val)
    if not math.isfinite(val0["loss"]):
        raise TrainingError(f"{name}: validation loss of the untrained model is not finite; check the data")
    m0 = {f"val/{k}": v for k, v in val0.items()}
    if eval_fn is not None:
        m0.update(eval_fn(model, 0))
    history = [m0]
    emit(m0, 0)
    best_loss, best_epoch, best_metrics = val0["loss"], 0, m0
    best_state = {k: v.detach().clone() for k, v in model.state_dict().items()}
    if checkpoint_fn is not None:
        checkpoint_fn(model, {"epoch": 0, "val_loss": best_loss})

    bad_epochs, stopped_early, epochs_run = 0, False, 0
    t_start = time.perf_counter()
    with _progress(progress) as bar:
        task = bar.add_task(f"{name} epoch 0/{cfg.epochs}", total=n_batches, info="")
        for epoch in range(1, cfg.epochs + 1):
            bar.reset(task, total=n_batches, description=f"{name} epoch {epoch}/{cfg.epochs}")
            model.train()
            t0 = time.perf_counter()
            perm = torch.randperm(n_train, generator=gen).to(device)
            sums: dict[str, Tensor] = {}
            gnorm_sum = torch.zeros((), device=device)
            for b in range(n_batches):
                idx = perm[b * bs : (b + 1) * bs]
                batch = tuple(t.index_select(0, idx) for t in train)
                loss, heads = loss_fn(model, batch)
                opt.zero_grad(set_to_none=True)
                loss.backward()
                gnorm = torch.nn.utils.clip_grad_norm_(model.parameters(), cfg.grad_clip)
                # One host sync per batch: cheap next to the step, and it stops before a bad update.
                if not bool(torch.isfinite(loss) & torch.isfinite(gnorm)):
                    model.load_state_dict(best_state)
                    what = "loss" if not torch.isfinite(loss) else "gradient norm"
                    raise TrainingError(
                        f"{name}: non-finite {what} at epoch {epoch}, batch {b}; kept the best checkpoint "
                        f"(epoch {best_epoch}); lower train.lr or check the data"
                    )
                opt.step()
                w = len(idx)
                for k, v in {"loss": loss, **heads}.items():
                    sums[k] = sums.get(k, 0.0) + v.detach() * w
                gnorm_sum += gnorm.detach()
                bar.advance(task)
            epoch_s = time.perf_counter() - t0
            metrics = {f"train/{k}": float(v) / n_train for k, v in sums.items()}
            vm = evaluate(model, loss_fn, val)
            if not math.isfinite(vm["loss"]):
                model.load_state_dict(best_state)
                raise TrainingError(
                    f"{name}: non-finite validation loss at epoch {epoch}; kept the best "
                    f"checkpoint (epoch {best_epoch}); lower train.lr or check the data"
                )
            metrics.update({f"val/{k}": v for k, v in vm.items()})
            metrics.update(
                {
                    "lr": float(opt.param_groups[0]["lr"]),
                    "grad_norm": float(gnorm_sum) / n_batches,
                    "epoch_s": epoch_s,
                    "samples_per_s": n_train / max(epoch_s, 1e-9),
                }
            )
            if eval_fn is not None:
                metrics.update(eval_fn(model, epoch))
            history.append(metrics)
            emit(metrics, epoch)
            epochs_run = epoch
            if vm["loss"] < best_loss:
                best_loss, best_epoch, best_metrics, bad_epochs = vm["loss"], epoch, metrics, 0
                best_state = {k: v.detach().clone() for k, v in model.state_dict().items()}
                if checkpoint_fn is not None:
                    checkpoint_fn(model, {"epoch": epoch, "val_loss": best_loss})
            else:
                bad_epochs += 1
            bar.update(task, info=f"val {vm['loss']:.4g} (best {best_loss:.4g} @ {best_epoch})")
            if cfg.patience and bad_epochs >= cfg.patience:
                stopped_early = True
                break
    train_s = time.perf_counter() - t_start
    if keep_best:
        model.load_state_dict(best_state)
    return FitResult(
        best_val_loss=best_loss,
        best_epoch=best_epoch,
        epochs_run=epochs_run,
        stopped_early=stopped_early,
        train_seconds=train_s,
        samples_per_s=n_train * epochs_run / train_s if epochs_run and train_s > 0 else 0.0,
        best_metrics=best_metrics,
        history=history,
    )
