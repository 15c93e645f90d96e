"""The paper's Tables 1 and 2 as transcribed in reports/reference/."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from neuroplan.errors import ArtifactError
from neuroplan.reporting.reference import (
    CATEGORIES,
    MODELS,
    MODES,
    SETUPS,
    TABLE1_COLUMNS,
    TABLE1_FILE,
    TABLE2_METRICS,
    load_reference,
    load_table1,
    load_table2,
)

REFERENCE = Path(__file__).resolve().parents[3] / "reports" / "reference"


def _v(t2, model: str, mode: str, setup: str, metric: str) -> float:
    row = t2[(t2.model == model) & (t2["mode"] == mode) & (t2.setup == setup) & (t2.metric == metric)]
    assert len(row) == 1
    return float(row["value"].iloc[0])


def test_table1_shape_and_spot_values() -> None:
    t1 = load_table1(REFERENCE / TABLE1_FILE)
    assert list(t1.index) == list(CATEGORIES) and list(t1.columns) == list(TABLE1_COLUMNS)
    assert t1["fm_theta"].tolist() == [0.015, 0.057, 0.016]
    assert t1["im_dtheta"].tolist() == [0.0143, 0.0313, 0.0139]
    assert t1.at["no_obstacle", "fm_g_xyz"] == pytest.approx(4.4e-4)
    assert t1.at["colliding", "im_dmgt"] == pytest.approx(9.0e-6)


def test_table2_full_grid_and_spot_values() -> None:
    _, t2 = load_reference(REFERENCE)
    assert len(t2) == len(MODELS) * len(MODES) * len(SETUPS) * len(TABLE2_METRICS) == 180
    assert set(t2.model) == set(MODELS) and set(t2.metric) == set(TABLE2_METRICS)
    assert _v(t2, "TM1", "cfg", "obstacle", "c") == 14.5
    assert _v(t2, "TM1", "cfg", "obstacle", "m") == 85.5
    assert _v(t2, "TM5", "cfg", "obstacle", "c") == 7.5
    assert _v(t2, "TM5", "cfg", "obstacle", "m") == 92.5
    assert _v(t2, "TM4", "ee_ik", "obstacle", "d_exec") == 0.297
    assert _v(t2, "TM2", "cfg", "no_obstacle", "alpha") == 30.47
    # TM1 EE+IK without obstacle is "--" everywhere (IK failure), and nothing else is.
    for metric in TABLE2_METRICS:
        assert math.isnan(_v(t2, "TM1", "ee_ik", "no_obstacle", metric))
    assert int(t2["value"].isna().sum()) == len(TABLE2_METRICS)
    ee_obs_m = [_v(t2, m, "ee_ik", "obstacle", "m") for m in MODELS]
    assert max(ee_obs_m) <= 57.0


def test_bad_reference_files_are_one_line_errors(tmp_path: Path) -> None:
    with pytest.raises(ArtifactError, match="missing"):
        load_table1(tmp_path / "nope.csv")
    bad = tmp_path / "t1.csv"
    bad.write_text((REFERENCE / TABLE1_FILE).read_text().replace("0.057", "abc"))
    with pytest.raises(ArtifactError, match="non-numeric"):
        load_table1(bad)
    lines = (REFERENCE / "table2_sim.csv").read_text().splitlines()
    short = tmp_path / "t2.csv"
    short.write_text("\n".join(lines[:-1]) + "\n")
    with pytest.raises(ArtifactError, match="missing 1 rows"):
        load_table2(short)
    dup = tmp_path / "t2dup.csv"
    dup.write_text("\n".join([*lines, lines[1]]) + "\n")
    with pytest.raises(ArtifactError, match="duplicate"):
        load_table2(dup)


PAPER = Path(__file__).resolve().parents[4] / "shared" / "paper" / "000_6efb92cba38dbefb.txt"


@pytest.mark.skipif(not PAPER.is_file(), reason="paper text not checked out beside the project")
def test_transcription_matches_the_paper_source() -> None:
    """Re-read both tables from the paper's LaTeX and compare every cell with the CSVs."""
    import re

    text = PAPER.read_text()
    t1_src = text[text.index(r"\label{tab:fm_im_test}") :]
    t1 = load_table1(REFERENCE / TABLE1_FILE)
    for cat, label in zip(CATEGORIES, ("No obstacle", "Colliding", "Non-colliding"), strict=True):
        line = next(ln for ln in t1_src.splitlines() if ln.strip().startswith(label + " "))
        cells = [float(c.split("\\\\")[0]) for c in line.split("&")[1:]]
        assert cells == pytest.approx(t1.loc[cat].tolist(), rel=1e-12), cat

    t2_src = text[
        text.index(r"\label{tab:tm_sim}") : text.index(r"\end{table}", text.index(r"\label{tab:tm_sim}"))
    ]
    _, t2 = load_reference(REFERENCE)
    found, tab, model, mode = {}, -1, None, None
    for ln in (s.strip() for s in t2_src.splitlines()):
        tab += ln.startswith(r"\begin{tabular}")
        if m := re.search(r"TM\}_(\d)", ln):
            model = f"TM{m.group(1)}"
        if ln.startswith("& Cfg.") or ln.startswith("& EE+IK"):
            mode, k = ("cfg" if "Cfg" in ln else "ee_ik"), 0
        if m := re.match(r"^(\S+) / (\S+) (&|\\\\)$", ln):
            metric = TABLE2_METRICS[k + (4 if tab == 1 else 0)]
            k += 1
            for setup, cell in zip(SETUPS, m.groups()[:2], strict=True):
                found[(model, mode, setup, metric)] = math.nan if cell == "--" else float(cell)
    assert len(found) == len(t2) == 180
    for row in t2.itertuples(index=False):
        want = found[(row.model, row.mode, row.setup, row.metric)]
        assert (math.isnan(want) and math.isnan(row.value)) or want == row.value, row
