"""The pose-use tables: a row per (variant, test family), c% / m% with standard errors per condition,
and the train-family x test-family matrix of the true-box rows."""

from __future__ import annotations

import math

from neuroplan.reporting.obstacle_input import (
    obstacle_input_frame,
    render_family_matrix,
    render_obstacle_input,
)


def _conds(true: float, swapped: float, none: float) -> dict:
    return {
        "true": {"episodes": 200, "c": true, "m": 100 - true},
        "swapped": {"episodes": 200, "c": swapped, "m": 100 - swapped},
        "none": {"episodes": 200, "c": none, "m": 100 - none},
    }


METRICS = {
    "TM6": {"midpoint": _conds(16.0, 16.0, 90.5), "anywhere": _conds(60.0, 61.0, 80.0)},
    "TM5A": {"midpoint": _conds(20.0, 45.0, 85.0), "anywhere": _conds(10.0, 40.0, 90.0)},
    # a file written before scene families: the conditions at the top, the paper's family
    "TM1": _conds(45.0, 50.0, 88.0),
}
FAMILY_OF = {"TM1": "midpoint", "TM6": "midpoint", "TM5A": "anywhere"}


def test_frame_has_a_row_per_variant_family_and_condition_with_standard_errors() -> None:
    frame = obstacle_input_frame(METRICS, FAMILY_OF, "midpoint")
    assert len(frame) == 3 * (2 + 2 + 1)
    row = frame[
        (frame.variant == "TM6") & (frame.tested_on == "midpoint") & (frame.condition == "none")
    ].iloc[0]
    assert math.isclose(row.c_se, 100 * math.sqrt(0.905 * 0.095 / 200))
    assert row.m == 100 - 90.5 and row.trained_on == "midpoint"
    assert set(frame[frame.variant == "TM1"].tested_on) == {"midpoint"}
    assert set(frame[frame.variant == "TM5A"].trained_on) == {"anywhere"}


def test_rendered_rows_carry_every_condition() -> None:
    r = render_obstacle_input(METRICS, FAMILY_OF, "midpoint")
    tm6 = next(line for line in r.markdown.splitlines() if line.startswith("| TM6 | midpoint | midpoint"))
    assert "16.0 ± 2.6 / 84.0 ± 2.6" in tm6 and "90.5 ± 2.1 / 9.5 ± 2.1" in tm6
    assert r.markdown.index("| TM1") < r.markdown.index("| TM6")
    assert r.csv.count("\n") == 16  # header + 15 rows
    assert "\\pm" in r.latex and "another episode's box" in r.latex


def test_family_matrix_is_the_true_box_rows_one_column_per_test_family() -> None:
    r = render_family_matrix(METRICS, FAMILY_OF, "midpoint")
    lines = r.markdown.splitlines()
    assert "tested on midpoint" in lines[0] and lines[0].index("midpoint") < lines[0].index("anywhere")
    tm5a = next(line for line in lines if line.startswith("| TM5A"))
    assert tm5a.split("|")[2].strip() == "anywhere"
    assert "20.0 ± 2.8 / 80.0 ± 2.8" in tm5a and "10.0 ± 2.1 / 90.0 ± 2.1" in tm5a
    tm1 = next(line for line in lines if line.startswith("| TM1"))
    assert tm1.rstrip(" |").endswith("--")  # never tested on anywhere
