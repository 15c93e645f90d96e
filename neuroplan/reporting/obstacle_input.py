"""The pose-use tables, from ``reports/metrics/obstacle_input/<variant>.json``
(:mod:`neuroplan.evaluation.obstacle_input`): per variant and test family, c% and m% with the true box,
another episode's box and no box; and the train-family x test-family matrix (true box)."""

from __future__ import annotations

import math

import pandas as pd

from neuroplan.evaluation.obstacle_input import CONDITIONS
from neuroplan.reporting.tables import Rendered, _csv, _md_table, tex_escape

LABELS = {"true": "true box", "swapped": "another episode's box", "none": "no box"}
RATES = ("c", "m")


def rate_se(rate: float, n: int) -> float:
    """Standard error (points) of a rate of ``rate`` % over ``n`` episodes."""
    p = rate / 100.0
    return 100.0 * math.sqrt(p * (1.0 - p) / n) if n else float("nan")


def by_family(metrics: dict, paper_family: str) -> dict[str, dict]:
    """``{family: {condition: ...}}`` of one variant's file; a file from before scene families (its
    conditions at the top) holds the paper's family."""
    return {paper_family: metrics} if set(metrics) <= set(CONDITIONS) else metrics


def obstacle_input_frame(
    metrics: dict[str, dict], family_of: dict[str, str], paper_family: str
) -> pd.DataFrame:
    """One row per (variant, test family, condition): ``trained_on``, ``episodes``, ``c``, ``c_se``,
    ``m``, ``m_se``."""
    rows = []
    for variant, per_file in sorted(metrics.items()):
        for family, per_condition in by_family(per_file, paper_family).items():
            for condition in CONDITIONS:
                vals = per_condition[condition]
                n = int(vals["episodes"])
                row = {
                    "variant": variant,
                    "trained_on": family_of.get(variant, paper_family),
                    "tested_on": family,
                    "condition": condition,
                    "episodes": n,
                }
                for rate in RATES:
                    row |= {rate: float(vals[rate]), f"{rate}_se": rate_se(float(vals[rate]), n)}
                rows.append(row)
    return pd.DataFrame(rows)


def _latex(header: list[str], rows: list[list[str]], align: str) -> str:
    body = " \\\\\n".join(" & ".join(tex_escape(c).replace("±", r"$\pm$") for c in r) for r in rows)
    return (
        f"\\begin{{tabular}}{{{align}}}\n\\toprule\n" + " & ".join(tex_escape(h) for h in header)
        + " \\\\\n\\midrule\n" + body + " \\\\\n\\bottomrule\n\\end{tabular}\n"
    )  # fmt: skip


def render_obstacle_input(metrics: dict[str, dict], family_of: dict[str, str], paper_family: str) -> Rendered:
    """(variant, test family) rows; per condition one ``c% / m%`` cell with standard errors."""
    frame = obstacle_input_frame(metrics, family_of, paper_family)
    header = [
        "Variant",
        "Trained on",
        "Tested on",
        "Episodes",
        *(f"{LABELS[c]}: c% / m%" for c in CONDITIONS),
    ]
    rows = []
    for (variant, tested), d in frame.groupby(["variant", "tested_on"], sort=True):
        by = d.set_index("condition")
        cells = [f"{by.c[c]:.1f} ± {by.c_se[c]:.1f} / {by.m[c]:.1f} ± {by.m_se[c]:.1f}" for c in CONDITIONS]
        first = CONDITIONS[0]
        rows.append(
            [str(variant), str(by.trained_on[first]), str(tested), str(int(by.episodes[first])), *cells]
        )
    align = "lllr" + "r" * len(CONDITIONS)
    return Rendered(
        "obstacle_input",
        "Obstacle input",
        _md_table(header, rows, align),
        _csv(frame),
        _latex(header, rows, align),
    )


def render_family_matrix(metrics: dict[str, dict], family_of: dict[str, str], paper_family: str) -> Rendered:
    """Train family x test family: each variant's c% / m% with the true box on every family."""
    frame = obstacle_input_frame(metrics, family_of, paper_family)
    true = frame[frame["condition"] == "true"]
    families = sorted(set(true["tested_on"]), key=lambda f: (f != paper_family, f))
    header = ["Variant", "Trained on", *(f"tested on {f}: c% / m%" for f in families)]
    rows = []
    for variant, d in true.groupby("variant", sort=True):
        by = d.set_index("tested_on")
        cells = [
            f"{by.c[f]:.1f} ± {by.c_se[f]:.1f} / {by.m[f]:.1f} ± {by.m_se[f]:.1f}" if f in by.index else "--"
            for f in families
        ]
        rows.append([str(variant), str(by.trained_on.iloc[0]), *cells])
    align = "ll" + "r" * len(families)
    csv = _csv(true[["variant", "trained_on", "tested_on", "episodes", "c", "c_se", "m", "m_se"]])
    return Rendered(
        "family_matrix",
        "Train x test family",
        _md_table(header, rows, align),
        csv,
        _latex(header, rows, align),
    )
