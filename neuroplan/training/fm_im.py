"""Train the forward model on D1 and the inverse model on D2 (SPEC §4, §5).

Both: validation split by setup (``setup_id``), seeded; NaN/inf in the inputs is a TrainingError
naming the array; normalisation statistics from the training split only; the best checkpoint is
``out_dir/model.pt``. Model initialisation is seeded from ``train.seed`` inside a forked RNG, so the
caller's global torch RNG is untouched.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as nnf
from torch import Tensor, nn

from neuroplan.codec import reduce_state
from neuroplan.config import FMConfig, IMConfig, TrainConfig, to_dict
from neuroplan.data.tables import Transitions
from neuroplan.errors import TrainingError
from neuroplan.models.checkpoint import save_checkpoint
from neuroplan.models.fm import ForwardModel
from neuroplan.models.im import InverseModel
from neuroplan.models.losses import action_loss, state_loss
from neuroplan.names import CHECKPOINT
from neuroplan.training.loop import FitResult, LossFn, MetricsFn, fit


def check_finite(dataset: str, arrays: Mapping[str, np.ndarray]) -> None:
    """Raise a one-line TrainingError naming the first array holding NaN/inf."""
    for name, x in arrays.items():
        bad = ~np.isfinite(np.asarray(x, dtype=np.float64))
        if bad.any():
            row = int(np.argwhere(bad)[0][0])
            raise TrainingError(
                f"{dataset}: array {name!r} has {int(bad.sum())} non-finite value(s) (first in row {row}); "
                "regenerate the dataset"
            )


def split_by_setup(setup_id: np.ndarray, val_fraction: float, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Row indices ``(train, val)``: whole setups go to one side; ``round(val_fraction * setups)`` (>= 1)
    randomly chosen setups (seeded) are validation. Needs at least 2 setups."""
    setups = np.unique(setup_id)
    if len(setups) < 2:
        raise TrainingError(f"need at least 2 setups to split off validation, got {len(setups)}")
    rng = np.random.default_rng(np.random.SeedSequence(seed))
    n_val = min(len(setups) - 1, max(1, round(val_fraction * len(setups))))
    val_setups = rng.permutation(setups)[:n_val]
    is_val = np.isin(setup_id, val_setups)
    return np.flatnonzero(~is_val), np.flatnonzero(is_val)


def _init_seeded(make: Callable[[], nn.Module], seed: int) -> nn.Module:
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(seed)
        return make()


def _summary(res: FitResult, n_train: int, n_val: int, tr_setups: int, va_setups: int) -> dict[str, float]:
    out: dict[str, float] = {
        "best_val_loss": res.best_val_loss,
        "best_epoch": float(res.best_epoch),
        "epochs_run": float(res.epochs_run),
        "stopped_early": float(res.stopped_early),
        "train_seconds": res.train_seconds,
        "samples_per_s": res.samples_per_s,
        "n_train": float(n_train),
        "n_val": float(n_val),
        "n_train_setups": float(tr_setups),
        "n_val_setups": float(va_setups),
    }
    out.update({k: v for k, v in res.best_metrics.items() if k.startswith(("train/", "val/"))})
    return out


def _checkpointer(path: Path, kind: str, cfg_dict: dict, n_train: int) -> Callable[[nn.Module, dict], None]:
    def save(model: nn.Module, info: dict) -> None:
        save_checkpoint(path, model, kind, cfg_dict, {**info, "n_train": n_train})

    return save


def _prepare(data: Transitions, train: TrainConfig, dataset: str, arrays: dict[str, np.ndarray]):
    if len(data) == 0:
        raise TrainingError(f"{dataset}: dataset is empty; generate it first")
    check_finite(dataset, arrays)
    tr, va = split_by_setup(np.asarray(data.setup_id), train.val_fraction, train.seed)
    n_setups = (len(np.unique(data.setup_id[tr])), len(np.unique(data.setup_id[va])))
    return tr, va, n_setups


def fm_loss_fn(weights: dict[str, float], collision_weight: float) -> LossFn:
    """``L_s(FM(s, a), s_next) + collision_weight * BCE(collision logit, collided)`` on
    ``(s, a, s_next, collided)`` batches; the BCE is logged as the ``collision`` term."""

    def loss_fn(m: nn.Module, batch: tuple[Tensor, ...]) -> tuple[Tensor, dict[str, Tensor]]:
        bs, ba, bn, bc = batch
        pred, logit = m.forward_with_collision(bs, ba)
        loss, heads = state_loss(pred, bn, weights)
        if logit is not None:
            bce = nnf.binary_cross_entropy_with_logits(logit, bc)
            loss, heads = loss + collision_weight * bce, {**heads, "collision": bce.detach()}
        return loss, heads

    return loss_fn


def train_fm(
    d1: Transitions,
    cfg: FMConfig,
    out_dir: str | Path,
    on_metrics: MetricsFn | None = None,
    device: torch.device | str | None = None,
    progress: bool = True,
) -> dict[str, float]:
    """Train the FM on ``d1``; writes ``out_dir/model.pt`` (best) and returns a summary of floats
    (best_val_loss, best_epoch, epochs_run, sizes, per-head ``train/<head>`` / ``val/<head>`` losses at
    the best epoch)."""
    s, a, s_next = (np.asarray(x, np.float64) for x in (d1.s, d1.a, d1.s_next))
    collided = np.asarray(d1.collided, np.float64)  # (N,) the simulator's own contact label
    tr, va, (n_trs, n_vas) = _prepare(d1, cfg.train, "D1", {"s": s, "a": a, "s_next": s_next})
    model = _init_seeded(lambda: ForwardModel(cfg), cfg.train.seed)
    model.fit_normalization(s[tr], a[tr], s_next[tr])
    loss_fn = fm_loss_fn(dict(cfg.head_weights), cfg.collision_weight)
    out = Path(out_dir)
    res = fit(
        model, loss_fn, (s[tr], a[tr], s_next[tr], collided[tr]), (s[va], a[va], s_next[va], collided[va]),
        cfg.train,
        on_metrics=on_metrics,
        checkpoint_fn=_checkpointer(out / CHECKPOINT, "fm", to_dict(cfg), len(tr)),
        device=device, progress=progress, name="fm",
    )  # fmt: skip
    return _summary(res, len(tr), len(va), n_trs, n_vas)


def train_im(
    d2: Transitions,
    cfg: IMConfig,
    out_dir: str | Path,
    on_metrics: MetricsFn | None = None,
    device: torch.device | str | None = None,
    progress: bool = True,
) -> dict[str, float]:
    """Train the IM on ``d2`` (target: the commanded action ``a``); writes ``out_dir/model.pt`` (best)
    and returns the same kind of summary as :func:`train_fm` (heads ``dtheta``, ``dmgt``)."""
    s, a, s_next = (np.asarray(x, np.float64) for x in (d2.s, d2.a, d2.s_next))
    tr, va, (n_trs, n_vas) = _prepare(d2, cfg.train, "D2", {"s": s, "a": a, "s_next": s_next})
    s_red = reduce_state(s_next)  # (N, 21)
    model = _init_seeded(lambda: InverseModel(cfg), cfg.train.seed)
    model.fit_normalization(s[tr], s_red[tr], a[tr])

    def loss_fn(m: nn.Module, batch: tuple[Tensor, ...]) -> tuple[Tensor, dict[str, Tensor]]:
        bs, br, ba = batch
        return action_loss(m(bs, br), ba, cfg.dtheta_weight, cfg.dmgt_weight)

    out = Path(out_dir)
    res = fit(
        model, loss_fn, (s[tr], s_red[tr], a[tr]), (s[va], s_red[va], a[va]), cfg.train,
        on_metrics=on_metrics,
        checkpoint_fn=_checkpointer(out / CHECKPOINT, "im", to_dict(cfg), len(tr)),
        device=device, progress=progress, name="im",
    )  # fmt: skip
    return _summary(res, len(tr), len(va), n_trs, n_vas)
