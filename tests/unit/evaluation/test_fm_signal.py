"""The FM-signal diagnosis: exact blocked-joint errors on hand-made rows, and the straight-line
measurement on real PyBullet setups (their lines split by what the simulator did)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch
from torch import Tensor, nn

from neuroplan.codec import ACTION_DIM, STATE, STATE_DIM
from neuroplan.config import EvalConfig, SceneConfig, TrackingConfig
from neuroplan.data.schema import read_theta_goal, read_trajectories
from neuroplan.data.tables import COLLIDING, NON_COLLIDING, Trajectories, Transitions
from neuroplan.evaluation.fm_signal import blocked_joint_errors, line_signal
from neuroplan.pipeline.context import StageContext
from neuroplan.pipeline.unscreened_data import unscreened_stage

DQ = 0.0625
_TH = STATE["theta"].slice


class NaiveFM(nn.Module):
    """Predicts theta + clip(a): a forward model that ignores the box; no collision head."""

    def __init__(self) -> None:
        super().__init__()
        self.unused = nn.Parameter(torch.zeros(()))  # rectify reads the dtype off a parameter

    def predict_state(self, s: Tensor, a: Tensor) -> Tensor:  # (B, 29), (B, 8) -> (B, 29)
        out = s.clone()
        out[:, _TH] = s[:, _TH] + a[:, :7].clamp(-DQ, DQ)
        return out


class OracleFM(NaiveFM):
    """Knows the realised step of each test row (looked up by its start theta); a constant head."""

    def __init__(self, rows: Transitions) -> None:
        super().__init__()
        self.theta_next = torch.as_tensor(rows.s_next[:, _TH]).float()
        self.bias = nn.Parameter(torch.zeros(()))

    def predict_state(self, s: Tensor, a: Tensor) -> Tensor:  # noqa: ARG002 (the FM's interface)
        out = s.clone()
        out[:, _TH] = self.theta_next
        return out

    def collision_logit(self, s: Tensor, a: Tensor) -> Tensor:  # noqa: ARG002 (the FM's interface)  (B,)
        return self.bias + 0.0 * s[:, 0]


def _rows() -> Transitions:
    """Three rows: colliding with joint 0 blocked (realised 0 of 0.05) and joint 1 free; one
    non-colliding row moving joint 2; joint 3 commanded below MOVING * dq_max everywhere."""
    s = np.zeros((3, STATE_DIM))
    a = np.zeros((3, ACTION_DIM))
    real = np.zeros((3, 7))
    a[0, :4] = [0.05, 0.05, 0.0, 0.01]
    real[0, :4] = [0.0, 0.05, 0.0, 0.01]
    a[1, :2] = [0.1, -0.03]  # joint 0 commanded past dq_max: clipped to 0.0625
    real[1, :2] = [0.01, -0.03]
    a[2, 2] = 0.04
    real[2, 2] = 0.04
    s_next = s.copy()
    s_next[:, _TH] = s[:, _TH] + real
    cat = np.array([COLLIDING, COLLIDING, NON_COLLIDING], np.int8)
    return Transitions(np.arange(3), cat, s, a, real, s_next)


def test_blocked_joint_errors_against_exact_toy_models() -> None:
    rows = _rows()
    naive = blocked_joint_errors(NaiveFM(), rows, DQ)
    assert naive["blocked"]["n"] == 2 and naive["free_in_colliding"]["n"] == 2
    assert naive["non_colliding"]["n"] == 1 and "collision_p" not in naive
    # Blocked: |0 + 0.05 - 0| and |0.0625 - 0.01| -> mean 0.05125; the naive FM explains nothing.
    assert naive["blocked"]["naive_mae"] == pytest.approx(0.05125)
    assert naive["blocked"]["fm_mae"] == pytest.approx(0.05125, abs=1e-7)
    assert naive["blocked"]["explained"] == pytest.approx(0.0, abs=1e-5)
    oracle = blocked_joint_errors(OracleFM(rows), rows, DQ)
    assert oracle["blocked"]["explained"] == pytest.approx(1.0, abs=1e-5)
    assert oracle["collision_p"] == pytest.approx({"collided": 0.5, "not_collided": 0.5})


class FreeIM(nn.Module):
    """The theta difference is unknown to the IM (reduced states), so it commands no motion."""

    def forward(self, s: Tensor, reduced_next: Tensor) -> Tensor:  # noqa: ARG002 (the IM's interface)  (B, 29), (B, 21) -> (B, 8)
        return torch.zeros(len(s), ACTION_DIM)


@pytest.fixture(scope="module")
def setups(tmp_path_factory: pytest.TempPathFactory) -> Trajectories:
    """Twelve real obstacle setups; s_T carries the goal configuration (no expert in between)."""
    root = tmp_path_factory.mktemp("signal")
    ctx = StageContext(TrackingConfig(enabled=False), None, root, "test", workers=1, show_progress=False)
    unscreened_stage(SceneConfig(), 12, 5, root / "set", ctx)
    test, goal = read_trajectories(root / "set"), read_theta_goal(root / "set")
    states = []
    for s, g in zip(test.states, goal, strict=True):
        sT = s[0].copy()
        sT[_TH] = g
        states.append(np.stack([s[0], sT]))
    return Trajectories(test.traj_id, test.has_obstacle, states, [np.zeros((1, ACTION_DIM))] * len(states))


def test_line_signal_splits_lines_by_the_simulator(setups: Trajectories) -> None:
    out = line_signal(NaiveFM(), FreeIM(), setups, SceneConfig(), EvalConfig(), 10, episodes=12)
    col, free = out["colliding_lines"], out["free_lines"]
    assert col["n"] + free["n"] == 12 and col["n"] > 0 and free["n"] > 0
    # The simulator follows a free line closely and is pushed off a colliding one.
    assert free["dev_executed"] < 0.01 < col["dev_executed"]
    # An IM commanding nothing leaves the rectified arm at the start: far from both kinds of line.
    assert min(col["dev_rectified"], free["dev_rectified"]) > 0.02
    assert min(col["theta_rectified"], free["theta_rectified"]) > 0.05
    assert np.isnan(col["p_line"])  # no collision head, no score
    again = line_signal(NaiveFM(), FreeIM(), setups, SceneConfig(), EvalConfig(), 10, episodes=12)
    assert json.dumps(again, sort_keys=True) == json.dumps(out, sort_keys=True)  # NaN-safe, exact
    first = line_signal(NaiveFM(), FreeIM(), setups, SceneConfig(), EvalConfig(), 10, episodes=3)
    assert first["colliding_lines"]["n"] + first["free_lines"]["n"] == 3


def test_line_signal_scores_paths_with_the_collision_head(setups: Trajectories) -> None:
    fm = OracleFM(_rows())
    fm.predict_state = NaiveFM().predict_state  # type: ignore[method-assign]
    with torch.no_grad():
        fm.bias.fill_(2.0)
    out = line_signal(fm, FreeIM(), setups, SceneConfig(), EvalConfig(), 10, episodes=12)
    for row in out.values():
        p = 1 / (1 + np.exp(-2.0))
        assert row["p_line"] == pytest.approx(p) and row["p_expert"] == pytest.approx(p)
        assert row["through_above_beside"] == 0.0  # a tie is not "above"


def test_the_stage_is_wired_into_the_pipeline(project_root: Path) -> None:
    import yaml

    stage = yaml.safe_load((project_root / "dvc.yaml").read_text())["stages"]["diagnose_fm"]
    assert "${paths.tm_test}/${paths.paper_family}" in stage["deps"] and "${paths.fm}" in stage["deps"]
    assert "${paths.metrics}/fm_signal.json" in stage["metrics"][0]


def test_line_signal_measures_each_candidate_beside_the_paper_s(setups: Trajectories) -> None:
    from neuroplan.training.joint_keeping import RECTIFICATIONS

    fm = OracleFM(_rows())
    fm.predict_state = NaiveFM().predict_state  # type: ignore[method-assign]
    base = line_signal(fm, FreeIM(), setups, SceneConfig(), EvalConfig(), 10, episodes=12)
    out = line_signal(
        fm,
        FreeIM(),
        setups,
        SceneConfig(),
        EvalConfig(),
        10,
        12,
        RECTIFICATIONS,
        {"other": OracleFM(_rows())},
    )
    for group, row in out.items():
        assert {k: v for k, v in row.items() if "__" not in k} == pytest.approx(base[group], nan_ok=True)
        # A box-blind exact FM tracks every line to within tol_cfg, and the EE follows by FK.
        assert row["theta_rectified__fm_track"] < EvalConfig().tol_cfg
        assert row["dev_rectified__fm_track"] < 0.01 < row["dev_rectified"]
        assert np.isfinite(row["dev_rectified__one_step"])
        assert row["p_line__other"] == pytest.approx(0.5) and row["through_above_beside__other"] == 0.0
