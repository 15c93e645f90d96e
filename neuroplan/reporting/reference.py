"""The paper's reference numbers (Tables 1 and 2), their vocabulary, and loaders that validate them.

Files (transcribed verbatim from the paper, see ``reports/reference/``):

* ``table1_fm_im.csv`` — one row per transition category (``category`` column: ``no_obstacle``,
  ``colliding``, ``non_colliding``) and the nine error columns of :data:`TABLE1_COLUMNS`.
* ``table2_sim.csv`` — long format ``model, mode, setup, metric, value``: 5 models × 2 modes ×
  2 setups × 9 metrics = 180 rows. An empty ``value`` is the paper's "--" (IK failure) and loads as NaN.
  Percentages are in percent (0–100), exactly as printed.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from neuroplan.errors import ArtifactError
from neuroplan.names import CATEGORIES, MODES, SETUPS, TABLE1_COLUMNS, TABLE2_METRICS, UNSCREENED

# Re-exported: the reporting code and its tests name them through this module.
__all__ = ["CATEGORIES", "MODES", "SETUPS", "TABLE1_COLUMNS", "TABLE2_METRICS"]

TABLE1_FILE = "table1_fm_im.csv"
TABLE2_FILE = "table2_sim.csv"

MODELS = ("TM1", "TM2", "TM3", "TM4", "TM5")
TABLE2_KEYS = ("model", "mode", "setup", "metric")


@dataclass(frozen=True)
class Column:
    """How one quantity is labelled and printed."""

    label: str  # Markdown / plain text header
    latex: str  # LaTeX header (math mode where needed)
    unit: str  # "" when dimensionless
    fmt: str  # "sci": 3 significant digits, scientific below 0.01; otherwise a format spec like ".1f"


TABLE1_META: dict[str, Column] = {
    "fm_theta": Column("FM θ", r"$\boldsymbol{\theta}$", "rad", "sci"),
    "fm_ef_xyz": Column("FM ef_xyz", r"$\mathbf{ef}_{xyz}$", "m", "sci"),
    "fm_ef_R": Column("FM ef_R", r"$\mathbf{ef}_R$", "rad", "sci"),
    "fm_g_xyz": Column("FM g_xyz", r"$\mathbf{g}_{xyz}$", "m", "sci"),
    "fm_g_R": Column("FM g_R", r"$\mathbf{g}_R$", "rad", "sci"),
    "fm_o_xyz": Column("FM o_xyz", r"$\mathbf{o}_{xyz}$", "m", "sci"),
    "fm_o_R": Column("FM o_R", r"$\mathbf{o}_R$", "rad", "sci"),
    "im_dtheta": Column("IM Δθ", r"$\Delta\boldsymbol{\theta}$", "rad", "sci"),
    "im_dmgt": Column("IM Δmgt", r"$\Delta mgt$", "", "sci"),
}

TABLE2_META: dict[str, Column] = {
    "c": Column("c%", r"$c\%$", "%", ".1f"),
    "m_raw": Column("m_raw%", r"$m_{raw}\%$", "%", ".1f"),
    "m": Column("m%", r"$m\%$", "%", ".1f"),
    "w": Column("w%", r"$w\%$", "%", ".1f"),
    "r": Column("r", r"$r$", "", ".2f"),
    "d_goal": Column("d_goal", r"$d_{goal}$", "m", ".3f"),
    "s": Column("s̄", r"$\bar{s}$", "m", ".3f"),
    "alpha": Column("ᾱ", r"$\bar{\alpha}$", "°", ".2f"),
    "d_exec": Column("d_exec", r"$d_{exec}$", "m", ".3f"),
}

CATEGORY_LABELS = {"no_obstacle": "No obstacle", "colliding": "Colliding", "non_colliding": "Non-colliding"}
MODE_LABELS = {"cfg": "Cfg.", "ee_ik": "EE+IK"}
SETUP_LABELS = {"no_obstacle": "No obstacle", "obstacle": "Obstacle", UNSCREENED: "Obstacle (unscreened)"}


def _read_csv(path: Path) -> pd.DataFrame:
    path = Path(path)
    if not path.is_file():
        raise ArtifactError(f"{path}: reference table missing; restore it from reports/reference/")
    try:
        return pd.read_csv(path, dtype=str, keep_default_na=False)
    except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError) as exc:
        raise ArtifactError(f"{path}: not a readable CSV ({str(exc).splitlines()[0]})") from None


def _to_float(series: pd.Series, path: Path, what: str) -> pd.Series:
    """Empty string -> NaN ("--"); anything else must be a finite number."""
    stripped = series.str.strip()
    values = pd.to_numeric(stripped.replace({"": np.nan, "--": np.nan}), errors="coerce")
    bad = values.isna() & ~stripped.isin(["", "--"])
    if bad.any():
        raise ArtifactError(f"{path}: {what} has a non-numeric value {series[bad].iloc[0]!r}")
    if np.isinf(values).any():
        raise ArtifactError(f"{path}: {what} has an infinite value")
    return values.astype(float)


def load_table1(path: Path) -> pd.DataFrame:
    """Paper Table 1: index :data:`CATEGORIES` (name ``category``) × :data:`TABLE1_COLUMNS`, floats."""
    path = Path(path)
    raw = _read_csv(path)
    expected = ["category", *TABLE1_COLUMNS]
    if list(raw.columns) != expected:
        raise ArtifactError(f"{path}: columns must be {', '.join(expected)}; got {', '.join(raw.columns)}")
    if sorted(raw["category"]) != sorted(CATEGORIES) or raw["category"].duplicated().any():
        raise ArtifactError(f"{path}: rows must be exactly {', '.join(CATEGORIES)}")
    df = raw.set_index("category").loc[list(CATEGORIES)]
    out = pd.DataFrame({c: _to_float(df[c], path, c) for c in TABLE1_COLUMNS}, index=df.index)
    if out.isna().any().any():
        raise ArtifactError(f"{path}: Table 1 has no '--' entries; every cell needs a number")
    if (out < 0).any().any():
        raise ArtifactError(f"{path}: errors cannot be negative")
    return out


def load_table2(path: Path) -> pd.DataFrame:
    """Paper Table 2, long format: columns ``model, mode, setup, metric, value`` (NaN = "--"),
    rows in the canonical order models × modes × setups × metrics."""
    path = Path(path)
    raw = _read_csv(path)
    expected = [*TABLE2_KEYS, "value"]
    if list(raw.columns) != expected:
        raise ArtifactError(f"{path}: columns must be {', '.join(expected)}; got {', '.join(raw.columns)}")
    for key, allowed in zip(TABLE2_KEYS, (MODELS, MODES, SETUPS, TABLE2_METRICS), strict=True):
        unknown = sorted(set(raw[key]) - set(allowed))
        if unknown:
            raise ArtifactError(f"{path}: unknown {key} {unknown[0]!r}; allowed: {', '.join(allowed)}")
    dup = raw.duplicated(list(TABLE2_KEYS))
    if dup.any():
        row = raw[dup].iloc[0]
        raise ArtifactError(f"{path}: duplicate row {'/'.join(row[list(TABLE2_KEYS)])}")
    grid = pd.MultiIndex.from_product([MODELS, MODES, SETUPS, TABLE2_METRICS], names=list(TABLE2_KEYS))
    indexed = raw.set_index(list(TABLE2_KEYS))
    missing = grid.difference(indexed.index)
    if len(missing):
        raise ArtifactError(f"{path}: missing {len(missing)} rows, e.g. {'/'.join(missing[0])}")
    values = _to_float(indexed.loc[grid, "value"], path, "value")
    out = values.reset_index()
    pct = out["metric"].isin(["c", "m_raw", "m", "w"])
    if ((out.loc[pct, "value"] < 0) | (out.loc[pct, "value"] > 100)).any():
        raise ArtifactError(f"{path}: percentages must lie in 0..100")
    return out


def load_reference(reference_dir: Path) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Both paper tables from ``reference_dir`` (``reports/reference``)."""
    reference_dir = Path(reference_dir)
    return load_table1(reference_dir / TABLE1_FILE), load_table2(reference_dir / TABLE2_FILE)
