"""The ablation table and the learning-curve figure, from ``reports/metrics/ablations/*.json``.

Input: a frame with one row per setting (the JSON files of :mod:`neuroplan.pipeline.ablation`):
``name, group, variant, d3_trajectories, episodes, c, c_se, m, m_se, limit_violation, overrides``
(``overrides`` a compact ``key=value`` string). Rates are percentages; ``*_se`` their standard errors.
"""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from neuroplan.artifacts import atomic_write
from neuroplan.reporting.tables import Rendered, _md_table

# The box an ablation result's collision term read along a path: the query's (s_0's) since
# 2026-12-25 (neuroplan/training/query_box.py). A result written before carries no `collision_box`
# and read the TM's own predicted box slots, unless it says `query_box: true`.
COLLISION_BOX = "query"


def collision_box(result: dict) -> str | None:
    """The box ``result``'s collision term read ("query" or "predicted"); None: no such term."""
    if not result.get("variant_config", {}).get("w_col", 0.0):
        return None
    return result.get("collision_box", COLLISION_BOX if result.get("query_box") else "predicted")


ABLATION_COLUMNS = (
    "name",
    "group",
    "variant",
    "overrides",
    "d3_trajectories",
    "episodes",
    "c",
    "c_se",
    "m",
    "m_se",
)


def flatten_overrides(overrides: dict, prefix: str = "") -> str:
    """``{"planner": {"margin": 0.06}}`` -> ``"planner.margin=0.06"`` (sorted, comma separated)."""
    items: list[str] = []
    for k, v in sorted(overrides.items()):
        key = f"{prefix}{k}"
        items += [flatten_overrides(v, key + ".")] if isinstance(v, dict) else [f"{key}={v}"]
    return ", ".join(i for i in items if i)


def render_ablations(frame: pd.DataFrame) -> Rendered:
    """Setting -> obstacle Cfg c% and m% with standard errors, sorted by group then D3 size."""
    df = frame.sort_values(["group", "d3_trajectories", "name"], kind="stable")
    header = [
        "Setting",
        "Variant",
        "Overrides",
        "D3",
        "Seeds",
        "Episodes",
        "c% (obstacle, Cfg)",
        "m% (obstacle, Cfg)",
    ]
    rows = [
        [
            r.name,
            r.variant,
            r.overrides or "--",
            f"{int(r.d3_trajectories):,}",
            str(_n_seeds(r)),
            str(int(r.episodes)),
            _rate(r, "c"),
            _rate(r, "m"),
        ]
        for r in df.itertuples(index=False)
    ]
    csv = df[list(ABLATION_COLUMNS)].to_csv(index=False, float_format="%.4g")
    tex_rows = " \\\\\n".join(
        " & ".join(c.replace("_", r"\_").replace("±", r"$\pm$") for c in r) for r in rows
    )
    latex = (
        "\\begin{tabular}{lllrrrcc}\n\\toprule\n"
        + " & ".join(h.replace("%", r"\%") for h in header)
        + " \\\\\n\\midrule\n"
        + tex_rows
        + " \\\\\n\\bottomrule\n\\end{tabular}\n"
    )
    return Rendered("ablations", "Ablations", _md_table(header, rows, "lllrrrrr"), csv, latex)


def _n_seeds(row) -> int:
    seeds = getattr(row, "seeds", None)
    return len(seeds) if isinstance(seeds, (list, tuple)) else 1


def _rate(row, key: str) -> str:
    """``mean ± se``, with the spread between seeds where there are several."""
    cell = f"{getattr(row, key):.1f} ± {getattr(row, f'{key}_se'):.1f}"
    return cell + (f" (SD {getattr(row, f'{key}_sd'):.1f})" if _n_seeds(row) > 1 else "")


def plot_learning_curves(frame: pd.DataFrame, out: Path) -> Path | None:
    """c% and m% against D3 size (log x) for every group with several sizes; None if there is none."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    groups = [g for g, d in frame.groupby("group") if g and d["d3_trajectories"].nunique() > 1]
    if not groups:
        return None
    fig, axes = plt.subplots(1, 2, figsize=(10, 4), sharex=True)
    for g in groups:
        d = frame[frame["group"] == g].sort_values("d3_trajectories")
        for ax, metric in zip(axes, ("c", "m"), strict=True):
            ax.errorbar(
                d["d3_trajectories"], d[metric], yerr=d[f"{metric}_se"], marker="o", capsize=3, label=g
            )
    for ax, title in zip(axes, ("collisions c% (obstacle, Cfg)", "success m% (obstacle, Cfg)"), strict=True):
        ax.set_xscale("log")
        ax.set_xlabel("D3 trajectories")
        ax.set_title(title)
        ax.grid(alpha=0.3)
        ax.legend()
    fig.tight_layout()
    out = Path(out)
    atomic_write(out, lambda tmp: fig.savefig(tmp, format="png", dpi=110))
    plt.close(fig)
    return out


__all__ = ["ABLATION_COLUMNS", "flatten_overrides", "plot_learning_curves", "render_ablations"]
