"""Table 2 metrics on hand-made executed episodes with known answers (no simulator)."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from neuroplan.evaluation.execution import Episode
from neuroplan.evaluation.sim_metrics import (
    METRIC_NAMES,
    episodes_frame,
    segment_angles_deg,
    sim_metrics,
    sim_metrics_table,
)


def make_episode(
    executed: np.ndarray,
    predicted: np.ndarray | None = None,
    reached: list[bool] | None = None,
    repeats: list[int] | None = None,
    ik_failed: list[bool] | None = None,
    collided: bool = False,
    attached: bool = True,
    final: tuple[float, float, float] = (0.0, 0.0, 0.0),
    goal: tuple[float, float, float] = (0.0, 0.0, 0.0),
    **meta: object,
) -> Episode:
    executed = np.asarray(executed, dtype=np.float64)
    T = len(executed)
    fail = np.zeros(T, bool) if ik_failed is None else np.asarray(ik_failed)
    executed = executed.copy()
    executed[fail] = np.nan
    return Episode(
        mode="ee_ik" if ik_failed is not None else "cfg",
        reached=np.ones(T, bool) if reached is None else np.asarray(reached),
        repeats=np.ones(T, np.int64) if repeats is None else np.asarray(repeats, np.int64),
        ik_failed=fail,
        collided_wp=np.zeros(T, bool),
        predicted_xyz=executed.copy() if predicted is None else np.asarray(predicted, np.float64),
        executed_xyz=executed,
        final_xyz=np.asarray(final, np.float64),
        goal_xyz=np.asarray(goal, np.float64),
        collided=collided,
        table_contact=False,
        self_collision=False,
        attached=attached,
        steps=int(np.sum(repeats)) + 1 if repeats is not None else T + 1,
        meta=dict(meta),
    )


# An L-shaped path: 0.1 m along x, then 0.1 m along y, then 0.2 m along y (straight on).
L_PATH = np.array([[0, 0, 0], [0.1, 0, 0], [0.1, 0.1, 0], [0.1, 0.3, 0]])


def test_all_nine_metrics_known_answers() -> None:
    a = make_episode(
        L_PATH,
        predicted=L_PATH + np.array([0, 0, 0.02]),  # every waypoint 2 cm off
        reached=[True, True, False, True],
        repeats=[1, 2, 20, 1],
        collided=False,
        attached=True,
        final=(0.1, 0.3, 0.0),
        goal=(0.1, 0.3, 0.03),
    )
    b = make_episode(
        L_PATH[:2],
        reached=[True, False],
        repeats=[4, 20],
        collided=True,
        attached=True,
        final=(0.1, 0.0, 0.0),
        goal=(0.1, 0.0, 0.05),
    )
    m = sim_metrics([a, b])
    assert set(m) == set(METRIC_NAMES)
    assert m["c%"] == pytest.approx(50.0)
    assert m["m_raw%"] == pytest.approx(100.0)
    assert m["m%"] == pytest.approx(50.0)
    assert m["w%"] == pytest.approx(100 * 4 / 6)
    assert m["r"] == pytest.approx((1 + 2 + 20 + 1 + 4 + 20) / 6)
    assert m["d_goal"] == pytest.approx((0.03 + 0.05) / 2)
    assert m["s_bar"] == pytest.approx((0.1 + 0.1 + 0.2 + 0.1) / 4)  # pooled over segments
    assert m["alpha_bar"] == pytest.approx((90.0 + 180.0) / 2)
    assert m["d_exec"] == pytest.approx((4 * 0.02 + 2 * 0.0) / 6)


def test_angle_convention() -> None:
    straight = np.array([[0, 0, 0], [1, 0, 0], [2, 0, 0]], float)
    reverse = np.array([[0, 0, 0], [1, 0, 0], [0, 0, 0]], float)
    diag = np.array([[0, 0, 0], [1, 0, 0], [2, 1, 0]], float)
    assert segment_angles_deg(straight)[0] == pytest.approx(180.0)
    assert segment_angles_deg(reverse)[0] == pytest.approx(0.0, abs=1e-6)
    assert segment_angles_deg(diag)[0] == pytest.approx(135.0)
    stalled = np.array([[0, 0, 0], [1, 0, 0], [1, 0, 0], [2, 0, 0]], float)
    assert len(segment_angles_deg(stalled)) == 0  # no direction at a zero-length step


def test_ik_failures_are_excluded_but_count_as_unreached() -> None:
    ep = make_episode(
        L_PATH,
        reached=[True, False, False, True],
        repeats=[3, 0, 0, 5],
        ik_failed=[False, True, True, False],
    )
    m = sim_metrics([ep])
    assert m["w%"] == pytest.approx(50.0)
    assert m["r"] == pytest.approx(4.0)
    # The executed path is waypoints 0 and 3 only: one step, no angle.
    assert m["s_bar"] == pytest.approx(np.linalg.norm(L_PATH[3] - L_PATH[0]))
    assert math.isnan(m["alpha_bar"])
    assert m["d_exec"] == pytest.approx(0.0)


def test_all_ik_failed_gives_nan_everywhere() -> None:
    ep = make_episode(L_PATH, reached=[False] * 4, repeats=[0] * 4, ik_failed=[True] * 4, attached=False)
    m = sim_metrics([ep, ep])
    assert all(math.isnan(v) for v in m.values())
    assert all(math.isnan(v) for v in sim_metrics([]).values())


def test_frame_round_trip_and_grouped_table() -> None:
    eps = [
        make_episode(L_PATH, collided=True, model="TM1", has_obstacle=True),
        make_episode(L_PATH, attached=False, model="TM1", has_obstacle=False),
        make_episode(L_PATH[:3], model="TM2", has_obstacle=True),
    ]
    frame = episodes_frame(eps)
    assert {"model", "has_obstacle", "d_goal", "success", "n_waypoints"} <= set(frame.columns)
    # Lists of floats survive a Parquet-style round trip.
    back = [Episode.from_row(r) for r in frame.to_dict(orient="records")]
    np.testing.assert_allclose(back[2].executed_xyz, eps[2].executed_xyz)
    assert back[0].meta == {"model": "TM1", "has_obstacle": True}
    assert sim_metrics(frame) == sim_metrics(eps)
    table = sim_metrics_table(frame, by=["model", "has_obstacle"])
    assert len(table) == 3
    row = table[(table.model == "TM1") & table.has_obstacle].iloc[0]
    assert row["c%"] == 100.0 and row["m%"] == 0.0 and row["episodes"] == 1
    assert isinstance(table, pd.DataFrame)


def test_frame_survives_parquet(tmp_path) -> None:
    eps = [make_episode(L_PATH, model="TM1"), make_episode(L_PATH[:2], model="TM1", collided=True)]
    path = tmp_path / "episodes.parquet"
    episodes_frame(eps).to_parquet(path)
    frame = pd.read_parquet(path)
    m_file, m_mem = sim_metrics(frame), sim_metrics(eps)
    for k in METRIC_NAMES:
        assert m_file[k] == pytest.approx(m_mem[k], nan_ok=True)
