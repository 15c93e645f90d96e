"""The obstacle-input table: one row per variant, c% / m% with standard errors per condition."""

from __future__ import annotations

import math

from neuroplan.reporting.obstacle_input import obstacle_input_frame, render_obstacle_input

METRICS = {
    "TM6": {
        "true": {"episodes": 200, "c": 16.0, "m": 76.5},
        "swapped": {"episodes": 200, "c": 16.0, "m": 50.5},
        "none": {"episodes": 200, "c": 90.5, "m": 7.5},
    },
    "TM1": {
        "true": {"episodes": 200, "c": 45.0, "m": 53.5},
        "swapped": {"episodes": 200, "c": 50.0, "m": 40.0},
        "none": {"episodes": 200, "c": 88.0, "m": 10.0},
    },
}


def test_frame_has_a_row_per_variant_and_condition_with_standard_errors() -> None:
    frame = obstacle_input_frame(METRICS)
    assert len(frame) == 6 and list(frame.variant.unique()) == ["TM1", "TM6"]
    row = frame[(frame.variant == "TM6") & (frame.condition == "none")].iloc[0]
    assert math.isclose(row.c_se, 100 * math.sqrt(0.905 * 0.095 / 200))
    assert row.m == 7.5


def test_rendered_rows_carry_every_condition() -> None:
    r = render_obstacle_input(METRICS)
    tm6 = next(line for line in r.markdown.splitlines() if line.startswith("| TM6"))
    assert "16.0 ± 2.6 / 76.5 ± 3.0" in tm6 and "90.5 ± 2.1 / 7.5 ± 1.9" in tm6
    assert r.markdown.index("| TM1") < r.markdown.index("| TM6")
    assert r.csv.count("\n") == 7  # header + 6 rows
    assert "\\pm" in r.latex and "another episode's box" in r.latex
