"""Per-epoch metric history: collected through the training callback, forwarded to MLflow and
written as a CSV for ``dvc plots``."""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from neuroplan.artifacts import atomic_write, is_runtime_key


class History:
    """A metrics callback ``(metrics, step)`` that records rows and forwards them to a tracker run."""

    def __init__(self, run=None, prefix: str = "") -> None:
        self.rows: dict[int, dict[str, float]] = {}
        self.run = run
        self.prefix = prefix

    def __call__(self, metrics: dict[str, float], step: int) -> None:
        self.rows.setdefault(step, {}).update(metrics)
        if self.run is not None:
            self.run.log_metrics({f"{self.prefix}{k}": v for k, v in metrics.items()}, step=step)

    def frame(self) -> pd.DataFrame:
        df = pd.DataFrame.from_dict(self.rows, orient="index").sort_index()
        df.index.name = "epoch"
        # dvc plots wants flat column names; "val/loss" -> "val_loss".
        df.columns = [c.replace("/", "_") for c in df.columns]
        return df.reset_index()

    def write(self, path: Path) -> Path:
        """Write the CSV (a DVC output) without the wall-clock columns (epoch_s, samples_per_s),
        which MLflow keeps: a byte-identical retraining must give a byte-identical CSV."""
        df = self.frame()
        df = df[[c for c in df.columns if not is_runtime_key(c)]]
        return atomic_write(Path(path), lambda tmp: df.to_csv(tmp, index=False, float_format="%.6g"))
