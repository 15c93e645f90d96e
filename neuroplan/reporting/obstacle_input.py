"""The obstacle-input table, from ``reports/metrics/obstacle_input/<variant>.json``
(:mod:`neuroplan.evaluation.obstacle_input`): c% and m% per variant and counterfactual box."""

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


def obstacle_input_frame(metrics: dict[str, dict]) -> pd.DataFrame:
    """One row per (variant, condition): ``episodes``, ``c``, ``c_se``, ``m``, ``m_se``."""
    rows = []
    for variant, per_condition in sorted(metrics.items()):
        for condition in CONDITIONS:
            vals = per_condition[condition]
            n = int(vals["episodes"])
            row = {"variant": variant, "condition": condition, "episodes": n}
            for rate in RATES:
                row |= {rate: float(vals[rate]), f"{rate}_se": rate_se(float(vals[rate]), n)}
            rows.append(row)
    return pd.DataFrame(rows)


def render_obstacle_input(metrics: dict[str, dict]) -> Rendered:
    """Variant rows; per condition one ``c% / m%`` cell with standard errors."""
    frame = obstacle_input_frame(metrics)
    header = ["Variant", "Episodes", *(f"{LABELS[c]}: c% / m%" for c in CONDITIONS)]
    rows = []
    for variant, d in frame.groupby("variant", sort=True):
        by = d.set_index("condition")
        cells = [f"{by.c[c]:.1f} ± {by.c_se[c]:.1f} / {by.m[c]:.1f} ± {by.m_se[c]:.1f}" for c in CONDITIONS]
        rows.append([str(variant), str(int(by.episodes[CONDITIONS[0]])), *cells])
    body = " \\\\\n".join(" & ".join(tex_escape(c).replace("±", r"$\pm$") for c in r) for r in rows)
    latex = (
        "\\begin{tabular}{lr" + "c" * len(CONDITIONS) + "}\n\\toprule\n"
        + " & ".join(tex_escape(h) for h in header)
        + " \\\\\n\\midrule\n" + body + " \\\\\n\\bottomrule\n\\end{tabular}\n"
    )  # fmt: skip
    markdown = _md_table(header, rows, "lr" + "r" * len(CONDITIONS))
    return Rendered("obstacle_input", "Obstacle input", markdown, _csv(frame), latex)
