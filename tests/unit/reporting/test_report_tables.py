"""Side-by-side rendering of Tables 1/2, timing and geometric metrics."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from neuroplan.errors import ArtifactError
from neuroplan.names import UNSCREENED
from neuroplan.reporting.reference import (
    CATEGORY_LABELS,
    MODELS,
    SETUP_LABELS,
    SETUPS,
    TABLE2_METRICS,
    load_reference,
)
from neuroplan.reporting.tables import (
    fmt,
    render_geometric,
    render_table1,
    render_table2,
    render_timing,
    write_rendered,
)

REFERENCE = Path(__file__).resolve().parents[3] / "reports" / "reference"
BASELINES = ("RRT-Connect", "straight_line")


@pytest.fixture(scope="module")
def paper() -> tuple[pd.DataFrame, pd.DataFrame]:
    return load_reference(REFERENCE)


def ours_table2(paper2: pd.DataFrame) -> pd.DataFrame:
    ours = paper2.copy()
    ours["value"] = ours["value"] * 0.5
    base = pd.DataFrame(
        [
            dict(model=b, mode="cfg", setup=s, metric=m, value=1.25)
            for b in BASELINES
            for s in SETUPS
            for m in TABLE2_METRICS
        ]
    )
    return pd.concat([ours, base], ignore_index=True)


def assert_balanced_latex(tex: str) -> None:
    for env in ("table", "tabular"):
        assert tex.count(rf"\begin{{{env}}}") == tex.count(rf"\end{{{env}}}") >= 1
    assert tex.count(r"\toprule") == tex.count(r"\bottomrule") == tex.count(r"\begin{tabular}")
    assert tex.count("{") == tex.count("}")
    # Each body row has as many cells as the column spec declares.
    for block in tex.split(r"\begin{tabular}")[1:]:
        head = block.replace("@{}", "")
        spec = head[1 : head.index("}")]
        ncols = sum(spec.count(c) for c in "lcr")
        rows = [ln for ln in block.splitlines() if ln.endswith(r"\\") and r"\multicolumn" not in ln]
        assert rows and all(ln.count("&") == ncols - 1 for ln in rows), spec


def test_fmt_matches_paper_style() -> None:
    assert [fmt(x, "sci") for x in (0.015, 0.010, 0.0143, 4.4e-4, 1.0e-3, 9.0e-6, 0.134)] == [
        "0.015",
        "0.010",
        "0.0143",
        "4.4e-4",
        "1.0e-3",
        "9.0e-6",
        "0.134",
    ]
    assert fmt(float("nan"), ".1f") == "--" and fmt(None, "sci") == "--"
    assert fmt(14.5, ".1f") == "14.5"


def test_table1_side_by_side(paper, tmp_path: Path) -> None:
    paper1, _ = paper
    ours = paper1 * 0.8
    r = render_table1(ours, paper1)
    for label in CATEGORY_LABELS.values():
        assert label in r.markdown
    assert "0.012 (paper 0.015)" in r.markdown
    assert "0.012 / 0.015" in r.latex
    csv = pd.read_csv(__import__("io").StringIO(r.csv))
    assert list(csv.columns) == ["category", "metric", "ours", "paper"] and len(csv) == 27
    assert_balanced_latex(r.latex)
    paths = write_rendered(r, tmp_path / "tables")
    assert sorted(p.name for p in paths) == ["table1_fm_im.csv", "table1_fm_im.md", "table1_fm_im.tex"]
    assert not list((tmp_path / "tables").glob("*.tmp"))


def test_table1_without_ours_shows_paper(paper) -> None:
    paper1, _ = paper
    r = render_table1(None, paper1)
    assert "-- (paper 0.057)" in r.markdown
    with pytest.raises(ArtifactError, match="missing column"):
        render_table1(paper1.drop(columns="fm_theta"), paper1)


def test_table2_every_paper_row_and_baselines(paper) -> None:
    _, paper2 = paper
    r = render_table2(ours_table2(paper2), paper2)
    md_lines = r.markdown.splitlines()
    for model in (*MODELS, *BASELINES):
        # One row per mode and setup for TMs, Cfg only for baselines.
        n = sum(line.startswith(f"| {model} |") for line in md_lines)
        assert n == (4 if model in MODELS else 2), model
    assert "7.2 (paper 14.5)" in r.markdown  # TM1 cfg obstacle c, halved
    assert "-- (paper --)" in r.markdown  # TM1 ee_ik no obstacle
    assert "| RRT-Connect | Cfg. | 1.2 |" in r.markdown or "| RRT-Connect | Cfg. | 1.3 |" in r.markdown
    assert "(paper" not in next(line for line in md_lines if line.startswith("| straight_line"))
    assert r"$\mathrm{TM}_{5}$" in r.latex and r"straight\_line" in r.latex
    assert_balanced_latex(r.latex)
    csv = pd.read_csv(__import__("io").StringIO(r.csv))
    assert len(csv) == 180 + 2 * 2 * 9
    assert csv.loc[csv.model == "RRT-Connect", "paper"].isna().all()


def test_table2_leaves_out_rows_that_did_not_run_on_a_setup(paper) -> None:
    """A variant evaluated only on another family's setups (here: only the unscreened set) gets no
    empty row in the setups it did not run on; the paper's own rows stay."""
    _, paper2 = paper
    extra = pd.DataFrame(
        [dict(model="TM5A", mode="cfg", setup=UNSCREENED, metric=m, value=2.5) for m in TABLE2_METRICS]
    )
    r = render_table2(pd.concat([ours_table2(paper2), extra], ignore_index=True), paper2)
    chunks = r.markdown.split("**")  # label, table, label, table, ...
    tables = dict(zip(chunks[1::2], chunks[2::2], strict=True))
    assert set(tables) == {SETUP_LABELS[s] for s in (*SETUPS, UNSCREENED)}
    with_row = [label for label, body in tables.items() if "| TM5A | Cfg. | 2.5 |" in body]
    assert with_row == [SETUP_LABELS[UNSCREENED]]
    assert "| TM5A |" not in "".join(tables[SETUP_LABELS[s]] for s in SETUPS)
    for model in MODELS:  # the paper's rows, both modes, in both paper setups
        assert sum(ln.startswith(f"| {model} |") for ln in r.markdown.splitlines()) == 4


def test_table2_rejects_unknown_metric(paper) -> None:
    _, paper2 = paper
    bad = pd.DataFrame([dict(model="TM1", mode="cfg", setup="obstacle", metric="speed", value=1.0)])
    with pytest.raises(ArtifactError, match="unknown metric"):
        render_table2(bad, paper2)


def test_timing_and_geometric() -> None:
    timing = pd.DataFrame(
        [
            dict(planner="RRT-Connect", kind="single", median_ms=153.2, p95_ms=812.0, max_ms=2000.0, n=50),
            dict(planner="TM1", kind="batched", median_ms=0.041, p95_ms=0.05, max_ms=0.08, n=200),
        ]
    )
    r = render_timing(timing)
    assert "| RRT-Connect | single | 153.2 | 812.0 | 2000.0 | 50 |" in r.markdown
    assert_balanced_latex(r.latex)
    geo = pd.DataFrame(
        [
            dict(variant=v, setup=s, metric=m, value=np.nan if m == "final_jump" and v == "TM2" else 0.5)
            for v in ("TM1", "TM2")
            for s in ("obstacle", "no_obstacle")
            for m in ("d_goal", "step_max", "final_jump")
        ]
    )
    g = render_geometric(geo)
    assert "Exploitation indicators" in g.markdown and "final_jump" in g.markdown
    assert "| TM2 | no_obstacle | --" in g.markdown
    assert_balanced_latex(g.latex)
