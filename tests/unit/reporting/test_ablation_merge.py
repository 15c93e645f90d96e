"""One experiment's seeds in two ablation files are summarised as one (reporting/ablation_merge.py)."""

from __future__ import annotations

import numpy as np
import pytest

from neuroplan.pipeline.ablation_run import summarise_seeds
from neuroplan.reporting.ablation_merge import merged_experiments

CONFIG = {"variant": "TM6A", "variant_config": {"w_col": 1.0}, "overrides": {"a": 1}}


def _seed(seed: int, c_true: int, c_swapped: int, n: int = 20) -> dict:
    """One seed's outcomes: ``c_true`` / ``c_swapped`` of ``n`` episodes collided (none reach)."""
    cond = {c: {"collided": np.arange(n) < k, "success": np.zeros(n, bool), "limit_violation": 0.0}
            for c, k in (("true", c_true), ("swapped", c_swapped))}  # fmt: skip
    return {"seed": seed, "families": {"anywhere": cond}}


def _result(name: str, per_seed: list[dict], **changes) -> dict:
    agg = summarise_seeds(per_seed, "anywhere")
    return {"name": name, "train_family": "anywhere", **CONFIG, **agg, **changes}


def test_two_files_of_one_experiment_give_the_summary_of_all_their_seeds() -> None:
    seeds = [_seed(0, 2, 10), _seed(1, 4, 12), _seed(2, 6, 14)]
    whole = summarise_seeds(seeds, "anywhere")["families"]
    split = [_result("w1_s12", seeds[1:]), _result("w1", seeds[:1])]
    (merged,) = merged_experiments(split)
    assert merged["name"] == "w1 + w1_s12" and merged["seeds"] == [0, 1, 2]  # ordered by first seed
    for family, conds in whole.items():
        for cond, rates in conds.items():
            for rate in ("c", "m"):
                got, want = merged["families"][family][cond][rate], rates[rate]
                assert got["per_seed"] == pytest.approx(want["per_seed"])
                assert (got["mean"], got["sd"]) == pytest.approx((want["mean"], want["sd"]))
                assert got["seeds"] == 3 and got["episodes"] == want["episodes"]
                assert got["ci"][0] <= got["mean"] <= got["ci"][1]


def test_other_settings_or_shared_seeds_are_not_merged() -> None:
    a = _result("a", [_seed(0, 2, 10)])
    assert merged_experiments([a, _result("b", [_seed(1, 4, 12)], overrides={"a": 2})]) == []
    assert merged_experiments([a, _result("c", [_seed(0, 4, 12)])]) == []  # seed 0 twice
    assert merged_experiments([a]) == []
