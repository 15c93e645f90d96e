"""Render our results beside the paper's as Markdown, CSV and LaTeX (booktabs).

Inputs (pandas DataFrames; ``None`` for "ours" renders the paper's numbers with ours as "--"):

* Table 1 ours: index ``no_obstacle, colliding, non_colliding`` × columns
  :data:`~neuroplan.reporting.reference.TABLE1_COLUMNS` (rad, m, or dimensionless).
* Table 2 ours: long ``model, mode, setup, metric, value``; percentages in 0–100. Models other than
  TM1–TM5 (``RRT-Connect``, ``straight-line``, ...) are baselines: rendered after the TMs, no paper value.
* timing: ``planner, kind, median_ms, p95_ms, max_ms, n``; ``kind`` is ``single`` or ``batched``,
  milliseconds per query as the caller measured them.
* geometric: long ``variant, setup, metric, value`` (``neuroplan.evaluation.geometric`` names).

Cell conventions: Markdown ``"0.012 (paper 0.015)"``, LaTeX ``"0.012 / 0.015"``, CSV separate
``ours`` / ``paper`` columns (empty = missing), and ``--`` for NaN / not available everywhere.
"""

from __future__ import annotations

import io
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from neuroplan.artifacts import write_text
from neuroplan.errors import ArtifactError
from neuroplan.names import UNSCREENED
from neuroplan.reporting.reference import (
    CATEGORIES,
    CATEGORY_LABELS,
    MODE_LABELS,
    MODELS,
    MODES,
    SETUP_LABELS,
    SETUPS,
    TABLE1_COLUMNS,
    TABLE1_META,
    TABLE2_KEYS,
    TABLE2_META,
    TABLE2_METRICS,
)

DASH = "--"
TIMING_COLUMNS = ("planner", "kind", "median_ms", "p95_ms", "max_ms", "n")
GEOMETRIC_COLUMNS = ("variant", "setup", "metric", "value")
# Names from neuroplan/evaluation/geometric.py that reveal rectification exploitation (paper Fig. 2):
# idling/oscillating in safe regions, then a jump to the goal.
EXPLOITATION_METRICS = ("oscillation_frac", "backtrack_frac", "final_jump", "unused_frac", "stationary_frac")


@dataclass(frozen=True)
class Rendered:
    """One table in three formats; ``name`` is the file stem under ``reports/tables/``."""

    name: str
    title: str
    markdown: str
    csv: str
    latex: str


def fmt(value: float | None, spec: str) -> str:
    """Format a number for display; NaN/None -> ``--``.

    ``spec == "sci"`` mimics the paper's Table 1: scientific with 2 digits below 0.01 (``4.4e-4``),
    otherwise 3 significant digits but at least 3 decimals (``0.015``, ``0.0143``, ``0.134``).
    """
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return DASH
    x = float(value)
    if not math.isfinite(x):
        return DASH if math.isnan(x) else ("inf" if x > 0 else "-inf")
    if spec != "sci":
        return format(x, spec)
    if x == 0:
        return "0"
    if abs(x) < 0.01:
        mantissa, exponent = f"{x:.1e}".split("e")
        return f"{mantissa}e{int(exponent)}"
    decimals = max(3, 2 - math.floor(math.log10(abs(x))))
    text = f"{x:.{decimals}f}"
    while decimals > 3 and text.endswith("0"):  # 0.0150 -> 0.015, as printed in the paper
        text, decimals = text[:-1], decimals - 1
    return text


def _md_cell(ours: float, paper: float | None, spec: str) -> str:
    """``ours (paper X)``; without a paper value (baselines) just ``ours``."""
    if paper is None:
        return fmt(ours, spec)
    return f"{fmt(ours, spec)} (paper {fmt(paper, spec)})"


def _tex_cell(ours: float, paper: float | None, spec: str) -> str:
    if paper is None:
        return fmt(ours, spec)
    return f"{fmt(ours, spec)} / {fmt(paper, spec)}"


def _md_table(header: Sequence[str], rows: Sequence[Sequence[str]], align: str) -> str:
    """GitHub Markdown table; ``align`` has one ``l``/``r`` per column."""
    cells = [[str(c).replace("|", "\\|") for c in r] for r in rows]
    sep = [":---" if a == "l" else "---:" for a in align]
    lines = ["| " + " | ".join(header) + " |", "| " + " | ".join(sep) + " |"]
    lines += ["| " + " | ".join(r) + " |" for r in cells]
    return "\n".join(lines) + "\n"


def tex_escape(text: str) -> str:
    """Escape LaTeX specials in plain text (model names, notes)."""
    repl = {
        "\\": r"\textbackslash{}",
        "&": r"\&",
        "%": r"\%",
        "$": r"\$",
        "#": r"\#",
        "_": r"\_",
        "{": r"\{",
        "}": r"\}",
        "~": r"\textasciitilde{}",
        "^": r"\textasciicircum{}",
    }
    return "".join(repl.get(ch, ch) for ch in text)


def _tex_unit(unit: str) -> str:
    return r"$^\circ$" if unit == "°" else tex_escape(unit)


def _tex_model(name: str) -> str:
    # TM1 -> $\mathrm{TM}_1$ as in the paper; anything else is plain escaped text.
    if len(name) > 2 and name[:2] == "TM" and name[2:].isdigit():
        return rf"$\mathrm{{TM}}_{{{name[2:]}}}$"
    return tex_escape(name)


def _tex_table(colspec: str, head: list[str], body: list[str], caption: str, label: str) -> str:
    """A complete booktabs ``table`` environment (needs ``\\usepackage{booktabs}``)."""
    lines = [
        r"\begin{table}[t]",
        r"\centering",
        r"\scriptsize",
        rf"\caption{{{caption}}}",
        rf"\label{{{label}}}",
        rf"\begin{{tabular}}{{{colspec}}}",
        r"\toprule",
        *head,
        r"\midrule",
        *body,
        r"\bottomrule",
        r"\end{tabular}",
        r"\end{table}",
    ]
    return "\n".join(lines) + "\n"


def _csv(df: pd.DataFrame) -> str:
    buf = io.StringIO()
    df.to_csv(buf, index=False, na_rep="", float_format="%.6g", lineterminator="\n")
    return buf.getvalue()


def _require(df: pd.DataFrame, columns: Sequence[str], what: str) -> None:
    if not isinstance(df, pd.DataFrame):
        raise ArtifactError(f"{what}: expected a DataFrame, got {type(df).__name__}")
    missing = [c for c in columns if c not in df.columns]
    if missing:
        raise ArtifactError(f"{what}: missing column(s) {', '.join(missing)}; need {', '.join(columns)}")


# ----------------------------------------------------------------------------------------- Table 1


def render_table1(ours: pd.DataFrame | None, paper: pd.DataFrame) -> Rendered:
    """Paper Table 1 (FM/IM test errors per transition category), ours beside the paper's."""
    if ours is not None:
        _require(ours, TABLE1_COLUMNS, "table 1 (ours)")
        unknown = sorted(set(map(str, ours.index)) - set(CATEGORIES))
        if unknown:
            raise ArtifactError(
                f"table 1 (ours): unknown category {unknown[0]!r}; use {', '.join(CATEGORIES)}"
            )

    def ours_at(cat: str, col: str) -> float:
        if ours is None or cat not in ours.index:
            return float("nan")
        return float(ours.at[cat, col])

    header = ["Category"] + [
        f"{TABLE1_META[c].label} [{TABLE1_META[c].unit}]" if TABLE1_META[c].unit else TABLE1_META[c].label
        for c in TABLE1_COLUMNS
    ]
    md_rows, tex_rows, long_rows = [], [], []
    for cat in CATEGORIES:
        md, tex = [CATEGORY_LABELS[cat]], [CATEGORY_LABELS[cat]]
        for col in TABLE1_COLUMNS:
            o, p = ours_at(cat, col), float(paper.at[cat, col])
            md.append(_md_cell(o, p, "sci"))
            tex.append(_tex_cell(o, p, "sci"))
            long_rows.append({"category": cat, "metric": col, "ours": o, "paper": p})
        md_rows.append(md)
        tex_rows.append(" & ".join(tex) + r" \\")
    tex_head = [
        r" & \multicolumn{7}{c}{Forward model} & \multicolumn{2}{c}{Inverse model} \\"
        r" \cmidrule(lr){2-8}\cmidrule(lr){9-10}",
        " & "
        + " & ".join(
            TABLE1_META[c].latex + (f" [{TABLE1_META[c].unit}]" if TABLE1_META[c].unit else "")
            for c in TABLE1_COLUMNS
        )
        + r" \\",
    ]
    caption = (
        r"FM and IM test errors per transition category (ours / paper). Mean absolute error; "
        r"rotations as mean geodesic angle."
    )
    return Rendered(
        name="table1_fm_im",
        title="Table 1 — forward / inverse model test errors",
        markdown=_md_table(header, md_rows, "l" + "r" * len(TABLE1_COLUMNS)),
        csv=_csv(pd.DataFrame(long_rows)),
        latex=_tex_table(
            "@{}l" + "c" * len(TABLE1_COLUMNS) + "@{}", tex_head, tex_rows, caption, "tab:fm_im_ours"
        ),
    )


# ----------------------------------------------------------------------------------------- Table 2


def _table2_rows(ours: pd.DataFrame | None, paper_rows: bool = True) -> list[tuple[str, str]]:
    """(model, mode) rows: every paper row (``paper_rows``), then baselines/extra models in order of
    appearance."""
    rows = [(m, mode) for m in MODELS for mode in MODES] if paper_rows else []
    if ours is not None:
        for m, mode in ours[["model", "mode"]].drop_duplicates().itertuples(index=False):
            if (str(m), str(mode)) not in rows:
                rows.append((str(m), str(mode)))
    return rows


def _check_table2(ours: pd.DataFrame) -> None:
    """One-line ArtifactError for missing columns, unknown keys or duplicate rows."""
    _require(ours, [*TABLE2_KEYS, "value"], "table 2 (ours)")
    for key, allowed in (("mode", MODES), ("setup", (*SETUPS, UNSCREENED)), ("metric", TABLE2_METRICS)):
        unknown = sorted(set(map(str, ours[key])) - set(allowed))
        if unknown:
            raise ArtifactError(f"table 2 (ours): unknown {key} {unknown[0]!r}; use {', '.join(allowed)}")
    if ours.duplicated(list(TABLE2_KEYS)).any():
        raise ArtifactError("table 2 (ours): duplicate model/mode/setup/metric rows")


def _value_map(frame: pd.DataFrame | None) -> dict[tuple[str, ...], float]:
    """(model, mode, setup, metric) -> value of a long Table 2 frame."""
    if frame is None:
        return {}
    return {tuple(map(str, k)): float(v) for *k, v in frame[[*TABLE2_KEYS, "value"]].itertuples(index=False)}


def _table2_header() -> tuple[list[str], str]:
    """Markdown header cells and the LaTeX header row of a Table 2 sub-table."""
    meta = [TABLE2_META[m] for m in TABLE2_METRICS]
    md = ["Model", "Mode"] + [f"{c.label} [{c.unit}]" if c.unit else c.label for c in meta]
    tex = " & ".join(c.latex + (f" [{_tex_unit(c.unit)}]" if c.unit else "") for c in meta)
    return md, f"Model & Mode & {tex} \\\\"


def _table2_setup(
    setup: str, rows: list[tuple[str, str]], ours: dict, paper: dict | None
) -> tuple[str, str, list]:
    """One setup's sub-table: (markdown, latex, long rows of ours/paper values). A (model, mode)
    row appears where it ran on ``setup`` or the paper has it (the unscreened set has no paper
    value), so a variant evaluated only on another family leaves no empty row; ``paper`` None: no
    paper column at all (a scene family the paper did not evaluate)."""
    ran = {(k[0], k[1]) for k in ours if k[2] == setup}
    with_paper = paper is not None and setup != UNSCREENED
    rows = [r for r in rows if r in ran or (with_paper and r[0] in MODELS)]
    header, tex_head = _table2_header()
    md_rows, tex_rows, long_rows = [], [], []
    prev_model = None
    for model, mode in rows:
        md = [model, MODE_LABELS.get(mode, mode)]
        tex = [_tex_model(model) if model != prev_model else "", MODE_LABELS.get(mode, mode)]
        if prev_model is not None and model != prev_model:
            tex_rows.append(r"\midrule")
        prev_model = model
        for metric in TABLE2_METRICS:
            key = (model, mode, setup, metric)
            o = ours.get(key, float("nan"))
            p = (
                paper.get(key, float("nan"))
                if paper is not None and model in MODELS and setup != UNSCREENED
                else None
            )
            md.append(_md_cell(o, p, TABLE2_META[metric].fmt))
            tex.append(_tex_cell(o, p, TABLE2_META[metric].fmt))
            long_rows.append(
                dict(zip((*TABLE2_KEYS, "ours", "paper"), (*key, o, np.nan if p is None else p), strict=True))
            )
        md_rows.append(md)
        tex_rows.append(" & ".join(tex) + r" \\")
    n = len(TABLE2_METRICS)
    markdown = f"**{SETUP_LABELS[setup]}**\n\n" + _md_table(header, md_rows, "ll" + "r" * n)
    caption = (
        rf"Simulator metrics, {SETUP_LABELS[setup].lower()} setups (ours / paper; rows without "
        r"a paper value are our baselines). ``--'': not computable (IK failure) or not run."
    )
    latex = _tex_table("@{}ll" + "c" * n + "@{}", [tex_head], tex_rows, caption, f"tab:sim_{setup}_ours")
    return markdown, latex, long_rows


def render_table2(
    ours: pd.DataFrame | None, paper: pd.DataFrame | None, family: str | None = None
) -> Rendered:
    """Paper Table 2 (simulator metrics), one sub-table per setup, ours beside the paper's; with a
    ``family`` (not the paper's box rule), its models' rows only and no paper column."""
    if ours is not None:
        _check_table2(ours)
    rows, ours_map = _table2_rows(ours, paper_rows=family is None), _value_map(ours)
    paper_map = _value_map(paper) if family is None else None
    setups = (*SETUPS, UNSCREENED) if any(k[2] == UNSCREENED for k in ours_map) else SETUPS
    parts = [_table2_setup(setup, rows, ours_map, paper_map) for setup in setups]
    return Rendered(
        name="table2_sim" if family is None else f"table2_{family}",
        title="Table 2 — simulator evaluation" + ("" if family is None else f", the `{family}` family"),
        markdown="\n".join(p[0] for p in parts),
        csv=_csv(pd.DataFrame([r for p in parts for r in p[2]])),
        latex="\n".join(p[1] for p in parts),
    )


# ------------------------------------------------------------------------------- timing, geometric


def render_timing(timing: pd.DataFrame) -> Rendered:
    """Planning time per query for every planner (single query and batched)."""
    _require(timing, TIMING_COLUMNS, "timing")
    header = ["Planner", "Mode", "median [ms]", "p95 [ms]", "max [ms]", "n"]
    md_rows, tex_rows = [], []
    for r in timing[list(TIMING_COLUMNS)].itertuples(index=False):
        n = DASH if pd.isna(r.n) else str(int(r.n))
        vals = [
            fmt(float(v), ".1f" if float(v) >= 10 else ".3g") if pd.notna(v) else DASH
            for v in (r.median_ms, r.p95_ms, r.max_ms)
        ]
        md_rows.append([str(r.planner), str(r.kind), *vals, n])
        tex_rows.append(" & ".join([_tex_model(str(r.planner)), tex_escape(str(r.kind)), *vals, n]) + r" \\")
    tex_head = [r"Planner & Mode & median [ms] & p95 [ms] & max [ms] & $n$ \\"]
    return Rendered(
        name="timing",
        title="Planning time per query",
        markdown=_md_table(header, md_rows, "llrrrr"),
        csv=_csv(timing[list(TIMING_COLUMNS)]),
        latex=_tex_table(
            "@{}llrrrr@{}", tex_head, tex_rows, "Planning time per query, one machine.", "tab:timing"
        ),
    )


def render_geometric(geometric: pd.DataFrame) -> Rendered:
    """Geometric metrics per variant × setup; exploitation indicators in their own sub-table."""
    _require(geometric, GEOMETRIC_COLUMNS, "geometric")
    df = geometric[list(GEOMETRIC_COLUMNS)].astype({"variant": str, "setup": str, "metric": str})
    if df.duplicated(["variant", "setup", "metric"]).any():
        raise ArtifactError("geometric: duplicate variant/setup/metric rows")
    wide = df.pivot(index=["variant", "setup"], columns="metric", values="value")
    wide = wide.reindex(df[["variant", "setup"]].drop_duplicates().itertuples(index=False, name=None))
    metrics = list(dict.fromkeys(df["metric"]))
    groups = [
        ("Path quality", [m for m in metrics if m not in EXPLOITATION_METRICS]),
        ("Exploitation indicators", [m for m in metrics if m in EXPLOITATION_METRICS]),
    ]
    md_parts, tex_parts = [], []
    for title, cols in groups:
        if not cols:
            continue
        rows = [[v, s, *(fmt(wide.at[(v, s), c], ".4g") for c in cols)] for v, s in wide.index]
        md_parts.append(
            f"**{title}**\n\n" + _md_table(["Variant", "Setup", *cols], rows, "ll" + "r" * len(cols))
        )
        tex_rows = [
            " & ".join([_tex_model(v), tex_escape(s), *r[2:]]) + r" \\"
            for (v, s), r in zip(wide.index, rows, strict=True)
        ]
        head = ["Variant & Setup & " + " & ".join(tex_escape(c) for c in cols) + r" \\"]
        label = "tab:geometric_" + title.split()[0].lower()
        tex_parts.append(
            _tex_table(
                "@{}ll" + "r" * len(cols) + "@{}",
                head,
                tex_rows,
                f"Geometric metrics: {title.lower()}.",
                label,
            )
        )
    return Rendered(
        name="geometric",
        title="Geometric metrics of predicted paths",
        markdown="\n".join(md_parts),
        csv=_csv(df),
        latex="\n".join(tex_parts),
    )


def write_rendered(rendered: Rendered, out_dir: Path) -> list[Path]:
    """Write ``<name>.md``, ``<name>.csv`` and ``<name>.tex`` atomically; returns the paths."""
    out_dir = Path(out_dir)
    return [
        write_text(out_dir / f"{rendered.name}.md", f"## {rendered.title}\n\n{rendered.markdown}"),
        write_text(out_dir / f"{rendered.name}.csv", rendered.csv),
        write_text(out_dir / f"{rendered.name}.tex", rendered.latex),
    ]
