"""Geometric metrics (SPEC §7.2) on hand-made paths, per-setup aggregation, and the 3D figure."""

from __future__ import annotations

import numpy as np
import pytest

from neuroplan.codec import OBSTACLE_SLICE, STATE
from neuroplan.evaluation.geometric import aggregate, geometric_metrics, path_metrics
from neuroplan.reporting.trajectory_figures import box_corners, plot_trajectories


def line(n: int, step: float, start=(0.0, 0.0, 0.0)) -> np.ndarray:
    return np.asarray(start) + np.arange(n)[:, None] * np.array([step, 0.0, 0.0])  # (n, 3)


def test_straight_path() -> None:
    P = line(6, 0.01, (0.01, 0, 0))[None]  # predicted 0.01 .. 0.06
    m = path_metrics(P, np.zeros((1, 3)), np.array([[0.07, 0, 0]]))
    assert m["d_init"][0] == pytest.approx(0.01)
    assert m["d_goal"][0] == pytest.approx(0.01)
    assert m["step_mean"][0] == pytest.approx(0.01)
    assert m["step_std"][0] == pytest.approx(0.0, abs=1e-12)
    assert m["step_max"][0] == pytest.approx(0.01)
    assert m["angle_mean"][0] == pytest.approx(180.0)
    assert m["eff_length"][0] == 1.0 and m["unused_frac"][0] == 0.0
    assert m["oscillation_frac"][0] == 0.0 and m["backtrack_frac"][0] == 0.0


def test_right_angles_and_reversals() -> None:
    square = np.array([[[0, 0, 0], [0.1, 0, 0], [0.1, 0.1, 0], [0, 0.1, 0]]], dtype=float)
    m = path_metrics(square, square[:, 0], square[:, -1])
    assert m["angle_mean"][0] == pytest.approx(90.0)
    osc = np.array([[[0, 0, 0], [0.05, 0, 0], [0.0, 0, 0], [0.05, 0, 0], [0.0, 0, 0]]], dtype=float)
    m = path_metrics(osc, np.zeros((1, 3)), np.array([[0.3, 0, 0]]))
    assert m["angle_mean"][0] == pytest.approx(0.0)
    assert m["oscillation_frac"][0] == 1.0
    assert m["backtrack_frac"][0] == pytest.approx(0.5)
    assert m["d_goal"][0] == pytest.approx(0.3)
    assert m["final_jump"][0] == pytest.approx(6.0)


def test_stationary_tail() -> None:
    P = np.concatenate([line(5, 0.02), np.repeat(line(5, 0.02)[-1:], 5, axis=0)])[None]  # 9 steps
    m = path_metrics(P, P[:, 0], P[:, -1])
    assert m["eff_length"][0] == pytest.approx(4 / 9)
    assert m["unused_frac"][0] == pytest.approx(5 / 9)
    assert m["stationary_frac"][0] == pytest.approx(5 / 9)
    assert m["angle_mean"][0] == pytest.approx(180.0)  # stationary pairs have no angle and are skipped


def test_aggregate_per_setup_from_states() -> None:
    B, T1 = 4, 6
    pred = np.zeros((B, T1, 29))
    ef = STATE["ef_xyz"].slice
    for i in range(B):
        pred[i, :, ef] = line(T1, 0.01 * (i + 1))
    s0, sT = np.zeros((B, 29)), np.zeros((B, 29))
    s0[:, OBSTACLE_SLICE] = -2.0
    s0[:2, OBSTACLE_SLICE] = 0.3  # first two: obstacle setups
    sT[:, ef] = pred[:, -1, ef]
    out = geometric_metrics(pred, s0, sT)
    assert out["obstacle/n"] == 2 and out["no_obstacle/n"] == 2 and out["all/n"] == 4
    assert out["obstacle/step_mean"] == pytest.approx(0.015)
    assert out["no_obstacle/step_mean"] == pytest.approx(0.035)
    assert out["all/d_goal"] == pytest.approx(0.0)
    only = aggregate(path_metrics(pred[:1, :, ef], s0[:1, ef], sT[:1, ef]), np.array([False]))
    assert "obstacle/d_goal" not in only and "no_obstacle/d_goal" in only


def test_box_corners_and_figure(tmp_path) -> None:
    c = box_corners(np.array([1.0, 2.0, 3.0, 0, 0, 0, 1]), (0.1, 0.3, 0.2))
    np.testing.assert_allclose(c.min(0), [0.95, 1.85, 2.9])
    rng = np.random.default_rng(0)
    paths = rng.normal(size=(4, 8, 3)) * 0.05
    obstacles = np.full((4, 7), -2.0)
    obstacles[:2] = [0.5, 0.0, 0.2, 0, 0, 0.38268343, 0.92387953]
    out = plot_trajectories(
        paths, paths[:, 0], paths[:, -1], obstacles, (0.1, 0.3, 0.2), tmp_path / "f.png", "TM"
    )
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert [p.name for p in tmp_path.iterdir()] == ["f.png"]
