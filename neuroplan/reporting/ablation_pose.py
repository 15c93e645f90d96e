"""The ablations' pose-use table: each setting's seeds on every family it was tested on, with the
true box, another episode's and none (``families`` of :mod:`neuroplan.pipeline.ablation_run`'s JSON).

A cell is the mean c% over the seeds, the SD between them and the two-level bootstrap 95 % interval
(:mod:`neuroplan.evaluation.seeds`); the last column is the pose-use gap: another episode's box minus
the true box, in points of c%.
"""

from __future__ import annotations

import pandas as pd

from neuroplan.evaluation.obstacle_input import CONDITIONS
from neuroplan.reporting.obstacle_input import LABELS
from neuroplan.reporting.tables import Rendered, _md_table, tex_escape


def ablation_pose_frame(results: list[dict]) -> pd.DataFrame:
    """One row per (setting, test family, condition, rate) of the results that hold ``families``."""
    rows = []
    for r in results:
        for family, conds in r.get("families", {}).items():
            for condition, rates in conds.items():
                for rate in ("c", "m"):
                    s = rates[rate]
                    rows.append(
                        {
                            "name": r["name"],
                            "trained_on": r.get("train_family", ""),
                            "tested_on": family,
                            "condition": condition,
                            "rate": rate,
                            "seeds": s["seeds"],
                            "mean": s["mean"],
                            "sd": s["sd"],
                            "ci_lo": s["ci"][0],
                            "ci_hi": s["ci"][1],
                            "per_seed": " ".join(f"{v:.1f}" for v in s["per_seed"]),
                        }
                    )
    return pd.DataFrame(rows)


def render_ablation_pose(results: list[dict]) -> Rendered | None:
    """Rows (setting, test family); per condition ``c% mean ± SD [95 % CI]``; the pose-use gap."""
    frame = ablation_pose_frame(results)
    if frame.empty:
        return None
    c = frame[frame["rate"] == "c"]
    header = ["Setting", "Trained on", "Tested on", "Seeds", *(f"c%, {LABELS[k]}" for k in CONDITIONS),
              "gap (another − true)", "m%, true box"]  # fmt: skip
    rows = []
    for (name, tested), d in c.groupby(["name", "tested_on"], sort=True):
        by = d.set_index("condition")
        cells = [
            f"{by['mean'][k]:.1f} ± {by['sd'][k]:.1f} [{by.ci_lo[k]:.0f}, {by.ci_hi[k]:.0f}]"
            for k in CONDITIONS
        ]
        m = frame[(frame["name"] == name) & (frame.tested_on == tested) & (frame.rate == "m")].set_index(
            "condition"
        )
        gap = by["mean"]["swapped"] - by["mean"]["true"]
        rows.append([str(name), str(by.trained_on.iloc[0]), str(tested), str(int(by.seeds.iloc[0])), *cells,
                     f"{gap:+.1f}", f"{m['mean']['true']:.1f} ± {m['sd']['true']:.1f}"])  # fmt: skip
    align = "lllr" + "r" * len(CONDITIONS) + "rr"
    body = " \\\\\n".join(" & ".join(tex_escape(x).replace("±", r"$\pm$") for x in r) for r in rows)
    latex = (
        f"\\begin{{tabular}}{{{align}}}\n\\toprule\n" + " & ".join(tex_escape(h) for h in header)
        + " \\\\\n\\midrule\n" + body + " \\\\\n\\bottomrule\n\\end{tabular}\n"
    )  # fmt: skip
    csv = frame.to_csv(index=False, float_format="%.4g")
    return Rendered("ablation_pose", "Pose use (ablations)", _md_table(header, rows, align), csv, latex)
