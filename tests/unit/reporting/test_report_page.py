"""reports/README.md assembled from the tables, figures and notes."""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from neuroplan.reporting.reference import load_reference
from neuroplan.reporting.report import write_report

REFERENCE = Path(__file__).resolve().parents[3] / "reports" / "reference"


def test_report_contains_both_tables_figures_and_caveats(tmp_path: Path) -> None:
    paper1, paper2 = load_reference(REFERENCE)
    base = pd.DataFrame([dict(model="RRT-Connect", mode="cfg", setup="obstacle", metric="c", value=0.0)])
    fig_dir = tmp_path / "reports" / "figures"
    fig_dir.mkdir(parents=True)
    fig = fig_dir / "tm_paths_3d.png"
    fig.write_bytes(b"\x89PNG")
    timing = pd.DataFrame([dict(planner="TM1", kind="single", median_ms=1.0, p95_ms=2.0, max_ms=3.0, n=5)])
    geo = pd.DataFrame([dict(variant="TM1", setup="obstacle", metric="oscillation_frac", value=0.1)])
    out = tmp_path / "reports"
    readme = write_report(
        out,
        paper1 * 2,
        pd.concat([paper2, base]),
        timing,
        geo,
        [fig, tmp_path / "gone.png"],
        REFERENCE,
        {"profile": "tiny", "counts": {"D1 transitions": 600}, "episodes": 10, "caveats": ["tiny run"]},
    )
    text = readme.read_text()
    assert readme == out / "README.md"
    for heading in (
        "What was run",
        "Table 1",
        "Table 2",
        "Planning time",
        "Geometric metrics",
        "Figures",
        "caveats",
    ):
        assert heading in text, heading
    assert "0.030 (paper 0.015)" in text  # Table 1, FM theta
    assert "14.5 (paper 14.5)" in text  # Table 2, TM1 cfg obstacle c
    assert "| RRT-Connect | Cfg. |" in text
    assert "![tm_paths_3d](figures/tm_paths_3d.png)" in text
    assert "gone.png" in text and "tiny run" in text and "600" in text
    assert "±15.8 points" in text  # 10 episodes
    names = sorted(p.name for p in (out / "tables").iterdir())
    assert names == sorted(
        f"{n}.{e}"
        for n in ("table1_fm_im", "table2_sim", "timing", "geometric")
        for e in ("md", "csv", "tex")
    )


def test_report_without_results_still_shows_paper(tmp_path: Path) -> None:
    readme = write_report(tmp_path, None, None, None, None, [], REFERENCE, {})
    text = readme.read_text()
    assert "-- (paper 0.015)" in text and "-- (paper 85.5)" in text
    assert "Not measured in this run" in text and "No figures" in text
    assert sorted(p.stem for p in (tmp_path / "tables").glob("*.md")) == ["table1_fm_im", "table2_sim"]


def _signal(explained: float) -> dict:
    joint = {"n": 3, "fm_mae": 0.01, "naive_mae": 0.03, "explained": explained}
    line = {"n": 2, "dev_rectified": 0.07, "theta_rectified": 0.4, "dev_executed": 0.05, "p_line": 0.9}
    line["p_expert"] = float("nan")
    return {
        "blocked_joints": {"blocked": joint, "free_in_colliding": joint, "non_colliding": joint},
        "lines": {
            "colliding_lines": {**line, "through_above_beside": 0.5},
            "free_lines": {**line, "through_above_beside": float("nan")},
        },
    }


def test_report_renders_the_fm_signal_section(tmp_path: Path) -> None:
    readme = write_report(tmp_path, None, None, None, None, [], REFERENCE, {}, fm_signal=_signal(0.667))
    text = readme.read_text()
    section = text.split("## Does the FM stop the arm where the box is?")[1].split("## Table 2")[0]
    assert "| blocked joints of colliding transitions | 3 | 0.0100 | 0.0300 | 0.67 |" in section
    assert (
        "| lines that collide (through the box) | 2 | 0.0500 | 0.0700 | 0.400 | 0.900 | -- | 0.50 |"
        in section
    )
    assert "| lines that do not | 2 | 0.0500 | 0.0700 | 0.400 | 0.900 | -- | -- |" in section
    assert "Collision head" not in section  # no head in these metrics
    csv = (tmp_path / "tables" / "fm_signal.csv").read_text().splitlines()
    assert csv[0].startswith("table,row,n,") and len(csv) == 6
    assert r"$\theta$" in (tmp_path / "tables" / "fm_signal.tex").read_text()


def test_report_tabulates_fm_signal_against_data_scale(tmp_path: Path) -> None:
    runs = []
    for n, explained in ((60000, 0.64), (30000, 0.6)):
        run = _signal(explained)
        run["blocked_joints"]["collision_p"] = {"collided": 0.9, "not_collided": 0.2}
        runs.append({"data": {"fm": {"samples": n}, "im": {"samples": n}}, **run})
    readme = write_report(tmp_path, None, None, None, None, [], REFERENCE, {}, fm_scale=runs)
    section = readme.read_text().split("## The FM signal against FM/IM data scale")[1].split("## ")[0]
    rows = [r for r in section.splitlines() if r.startswith("| 30,000") or r.startswith("| 60,000")]
    assert rows == [
        "| 30,000 / 30,000 | 0.60 | 0.0700 | 0.0700 | 0.0500 | 0.900 / 0.200 |",
        "| 60,000 / 60,000 | 0.64 | 0.0700 | 0.0700 | 0.0500 | 0.900 / 0.200 |",
    ]
    one = write_report(tmp_path / "one", None, None, None, None, [], REFERENCE, {}, fm_scale=runs[:1])
    assert "No other data scale measured" in one.read_text()


def test_report_shows_each_signal_candidate(tmp_path: Path) -> None:
    run = _signal(0.5)
    for group, (dev, p) in (("colliding_lines", (0.05, 0.9)), ("free_lines", (0.01, 0.2))):
        run["lines"][group].update(
            {"dev_rectified__fm_track": dev, "theta_rectified__fm_track": 0.1, "p_expert": 0.8}
        )
        run["lines"][group].update(
            {"p_line__contact": p, "p_expert__contact": 0.3, "through_above_beside__contact": 1.0}
        )
    bins = [
        {"lo": 0.0, "hi": 0.5, "n": 4, "mean_p": 0.1, "rate": 0.25},
        {"lo": 0.5, "hi": 1.0, "n": 0, "mean_p": float("nan"), "rate": float("nan")},
    ]
    run["calibration"] = {"contact": {"contact": bins}}
    text = write_report(tmp_path, None, None, None, None, [], REFERENCE, {}, fm_signal=run).read_text()
    assert "| fm_track | 0.0100 | 0.0500 | 0.100 | 0.100 |" in text
    assert "| recursive (paper) | 0.0700 | 0.0700 | 0.400 | 0.400 |" in text
    assert "| contact | 0.300 | 0.900 | 0.200 | 1.00 |" in text
    assert "| FM head | 0.800 | 0.900 | 0.900 | 0.50 |" in text
    assert "- contact vs `contact`: 0.10→0.25 (4)\n" in text
    plain = write_report(tmp_path / "p", None, None, None, None, [], REFERENCE, {}, fm_signal=_signal(0.5))
    assert "candidate" not in plain.read_text()  # no candidates measured, no candidate tables
