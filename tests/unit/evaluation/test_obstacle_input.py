"""Counterfactual obstacle inputs: only the obstacle slice of the chosen rows changes, as specified."""

from __future__ import annotations

import numpy as np
import pytest

from neuroplan.codec import NO_OBSTACLE_VALUE, OBSTACLE_SLICE, STATE_DIM, has_obstacle
from neuroplan.errors import NeuroplanError
from neuroplan.evaluation.obstacle_input import CONDITIONS, counterfactual_queries


def _queries(n: int = 6) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(0)
    s0, sT = rng.normal(size=(n, STATE_DIM)), rng.normal(size=(n, STATE_DIM))
    sT[:, OBSTACLE_SLICE] = s0[:, OBSTACLE_SLICE]  # one box per query, in both states
    return s0, sT


def _outside(a: np.ndarray) -> np.ndarray:
    return np.delete(a, np.r_[OBSTACLE_SLICE], axis=1)


@pytest.mark.parametrize("condition", CONDITIONS)
def test_only_the_obstacle_slice_of_the_chosen_rows_changes(condition: str) -> None:
    s0, sT = _queries()
    before = s0.copy(), sT.copy()
    rows = np.array([1, 3, 4])
    q0, qT = counterfactual_queries(s0, sT, rows, condition)
    assert q0.shape == s0.shape and qT.shape == sT.shape
    np.testing.assert_array_equal(s0, before[0])  # the inputs are left alone
    np.testing.assert_array_equal(sT, before[1])
    others = np.setdiff1d(np.arange(len(s0)), rows)
    np.testing.assert_array_equal(q0[others], s0[others])
    np.testing.assert_array_equal(_outside(q0), _outside(s0))
    np.testing.assert_array_equal(_outside(qT), _outside(sT))
    np.testing.assert_array_equal(q0[:, OBSTACLE_SLICE], qT[:, OBSTACLE_SLICE])  # still one box each


def test_swapped_gives_each_row_the_previous_rows_box() -> None:
    s0, sT = _queries()
    rows = np.array([0, 2, 5])
    q0, _ = counterfactual_queries(s0, sT, rows, "swapped")
    for k, r in enumerate(rows):
        np.testing.assert_array_equal(q0[r, OBSTACLE_SLICE], s0[rows[k - 1], OBSTACLE_SLICE])
        assert not np.array_equal(q0[r, OBSTACLE_SLICE], s0[r, OBSTACLE_SLICE])  # never its own


def test_none_and_true() -> None:
    s0, sT = _queries()
    rows = np.array([2, 3])
    q0, qT = counterfactual_queries(s0, sT, rows, "none")
    assert (q0[rows, OBSTACLE_SLICE] == NO_OBSTACLE_VALUE).all()
    assert not has_obstacle(q0[rows]).any() and not has_obstacle(qT[rows]).any()
    t0, tT = counterfactual_queries(s0, sT, rows, "true")
    np.testing.assert_array_equal(t0, s0)
    np.testing.assert_array_equal(tT, sT)


def test_bad_conditions_are_refused() -> None:
    s0, sT = _queries()
    with pytest.raises(ValueError, match="unknown obstacle-input condition"):
        counterfactual_queries(s0, sT, np.array([0, 1]), "moved")
    with pytest.raises(NeuroplanError, match="at least two"):
        counterfactual_queries(s0, sT, np.array([0]), "swapped")
