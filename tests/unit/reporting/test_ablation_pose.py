"""Seeds of an ablation setting: the driver's aggregate (summarise_seeds) and the pose-use table."""

from __future__ import annotations

import numpy as np
import pytest

from neuroplan.pipeline.ablation_run import summarise_seeds
from neuroplan.reporting.ablation_pose import render_ablation_pose


def _seed(seed: int, c_true: int, c_swapped: int, n: int = 20) -> dict:
    def conds(c: int) -> dict:
        collided = list(np.arange(n) < c)
        return {"collided": collided, "success": [not x for x in collided], "limit_violation": 0.0}

    fam = {"true": conds(c_true), "swapped": conds(c_swapped), "none": conds(n)}
    return {"seed": seed, "families": {"anywhere": fam, "midpoint": fam}}


def test_seed_aggregate_headline_and_spread() -> None:
    per_seed = [_seed(0, 2, 10), _seed(1, 4, 12), _seed(2, 6, 14)]  # c true 10 / 20 / 30 %
    agg = summarise_seeds(per_seed, "anywhere")
    assert agg["seeds"] == [0, 1, 2] and agg["episodes"] == 20
    assert agg["c"] == pytest.approx(20.0) and agg["c_sd"] == pytest.approx(10.0)
    assert agg["c_se"] == pytest.approx(10.0 / np.sqrt(3))  # between-seed SD / sqrt(k)
    assert agg["m"] == pytest.approx(80.0)
    assert agg["families"]["anywhere"]["swapped"]["c"]["per_seed"] == pytest.approx([50.0, 60.0, 70.0])
    one = summarise_seeds(per_seed[:1], "anywhere")
    assert one["c_se"] == pytest.approx(100 * np.sqrt(0.1 * 0.9 / 20))  # binomial for one seed


def test_pose_table_rows_and_gap() -> None:
    agg = summarise_seeds([_seed(0, 2, 10), _seed(1, 4, 12)], "anywhere")
    r = render_ablation_pose(
        [{"name": "any_tm5", "train_family": "anywhere", **agg}, {"name": "old", "c": 1.0}]
    )
    rows = [line for line in r.markdown.splitlines() if line.startswith("| any_tm5")]
    assert len(rows) == 2  # one per test family; a result without families adds none
    cells = [c.strip() for c in rows[0].strip("|").split("|")]
    assert cells[:4] == ["any_tm5", "anywhere", "anywhere", "2"]
    assert cells[4].startswith("15.0 ± 7.1 [") and cells[-2] == "+40.0"
    assert "10.0 15.0" not in r.csv and "10.0 20.0" in r.csv  # per-seed rates kept
    assert render_ablation_pose([{"name": "old", "c": 1.0}]) is None
