"""Seed aggregation: known per-seed outcomes give the known mean, spread and interval."""

import numpy as np
import pytest

from neuroplan.evaluation.seeds import seed_summary


def _outcomes(rates: list[float], n: int) -> list[np.ndarray]:
    return [np.arange(n) < round(r * n / 100) for r in rates]


def test_mean_and_sd_over_seeds():
    s = seed_summary(_outcomes([10.0, 20.0, 30.0], 10))
    assert s["per_seed"] == pytest.approx([10.0, 20.0, 30.0])
    assert s["mean"] == pytest.approx(20.0)
    assert s["sd"] == pytest.approx(10.0)  # ddof 1: sqrt((100 + 0 + 100) / 2)
    assert (s["seeds"], s["episodes"]) == (3, 30)
    lo, hi = s["ci"]
    assert 0.0 <= lo < 20.0 < hi <= 100.0


def test_interval_known_when_episodes_cannot_vary():
    # Seed A never collides, seed B always does: resampling episodes changes nothing and two drawn
    # seeds give 0, 50 or 100 % with probabilities 1/4, 1/2, 1/4, so the 95 % interval is [0, 100].
    s = seed_summary([np.zeros(50, bool), np.ones(50, bool)])
    assert s["mean"] == pytest.approx(50.0)
    assert s["ci"] == pytest.approx([0.0, 100.0])
    same = seed_summary([np.ones(20, bool)] * 3)
    assert (same["mean"], same["sd"], same["ci"]) == (100.0, 0.0, [100.0, 100.0])


def test_one_seed_has_no_spread_and_the_episode_interval():
    s = seed_summary(_outcomes([25.0], 200))
    assert s["sd"] == 0.0
    half = s["ci"][1] - s["ci"][0]
    se = 100 * np.sqrt(0.25 * 0.75 / 200)
    assert 3.0 * se < half < 5.0 * se  # ~ 2 x 1.96 SE wide


def test_deterministic_and_rejects_empty():
    a, b = (seed_summary(_outcomes([10.0, 40.0], 30)) for _ in range(2))
    assert a == b
    with pytest.raises(ValueError):
        seed_summary([])
    with pytest.raises(ValueError):
        seed_summary([np.zeros(0, bool)])
