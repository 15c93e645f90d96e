"""Rectification (SPEC §5): endpoints, shapes, frozen FM/IM, exactness for an exact FM/IM pair; the
joint-keeping rectifications (issue 27) on a toy FM with a known wall."""

from __future__ import annotations

import torch
from torch import nn

from neuroplan.codec import REDUCED_INDEX, STATE
from neuroplan.models.kinematics import ee_pose
from neuroplan.training.joint_keeping import Tracking, rectify_with
from neuroplan.training.rectification import rectify

_TH, _MGT = STATE["theta"].slice, STATE["mgt"].slice
_EF = slice(STATE["ef_xyz"].start, STATE["ef_R"].slice.stop)  # 7 slots that hold M @ theta in the toy


class ToyFM(nn.Module):
    """Exact kinematic toy: theta' = theta + dtheta, (ef_xyz, ef_R) = M theta', rest copied."""

    def __init__(self, M: torch.Tensor) -> None:
        super().__init__()
        self.M = nn.Parameter(M.clone())

    def predict_state(self, s: torch.Tensor, a: torch.Tensor) -> torch.Tensor:  # (B, 29), (B, 8)
        theta = s[:, _TH] + a[:, :7]
        out = s.clone()
        out[:, _TH] = theta
        out[:, _MGT] = (s[:, _MGT] + a[:, 7:]).clamp(0, 1)
        out[:, _EF] = theta @ self.M.T
        return out


class ToyIM(nn.Module):
    """Exact inverse of :class:`ToyFM`: theta' = M^-1 (ef_xyz, ef_R) from the reduced next state."""

    def __init__(self, M: torch.Tensor) -> None:
        super().__init__()
        self.M = nn.Parameter(M.clone())

    def forward(self, s: torch.Tensor, s_next_reduced: torch.Tensor) -> torch.Tensor:  # -> (B, 8)
        full = torch.zeros(s.shape[0], 29, dtype=s.dtype)
        full[:, torch.as_tensor(REDUCED_INDEX)] = s_next_reduced
        theta_next = torch.linalg.solve(self.M, full[:, _EF].T).T
        return torch.cat([theta_next - s[:, _TH], torch.zeros(s.shape[0], 1, dtype=s.dtype)], dim=1)


def toy_pair(seed: int = 0) -> tuple[ToyFM, ToyIM]:
    g = torch.Generator().manual_seed(seed)
    M = torch.eye(7) + 0.3 * torch.randn(7, 7, generator=g)
    return ToyFM(M), ToyIM(M)


def _feasible(fm: ToyFM, B: int, T1: int, seed: int = 1) -> tuple[torch.Tensor, torch.Tensor]:
    """A start (B, 29) and a trajectory (B, T1, 29) produced by the toy dynamics itself."""
    g = torch.Generator().manual_seed(seed)
    s0 = torch.randn(B, 29, generator=g)
    s0[:, _MGT] = 0.0
    with torch.no_grad():
        s0[:, _EF] = s0[:, _TH] @ fm.M.T
        states, s = [], s0
        for _ in range(T1):
            a = torch.cat([0.05 * torch.randn(B, 7, generator=g), torch.zeros(B, 1)], dim=1)
            s = fm.predict_state(s, a)
            states.append(s)
    pred = torch.stack(states, dim=1)
    pred[..., _MGT] = -20.0  # raw TM output: the mgt slot is a logit (sigmoid ~ 0)
    return s0, pred


def test_shapes_and_fixed_endpoints() -> None:
    fm, im = toy_pair()
    s0, pred = _feasible(fm, B=5, T1=7)
    sT = torch.randn(5, 29)
    rect = rectify(torch.randn_like(pred), s0, fm, im)
    assert rect.states.shape == (5, 7, 29)
    assert rect.actions.shape == (5, 7, 8)
    full = rect.full(s0, sT)
    assert full.shape == (5, 9, 29)
    assert torch.equal(full[:, 0], s0) and torch.equal(full[:, -1], sT)


def test_exact_pair_reproduces_a_feasible_prediction() -> None:
    fm, im = toy_pair()
    s0, pred = _feasible(fm, B=4, T1=10)
    rect = rectify(pred, s0, fm, im)
    target = pred.clone()
    target[..., _MGT] = torch.sigmoid(pred[..., _MGT])
    torch.testing.assert_close(rect.states, target, atol=1e-4, rtol=1e-4)


def test_infeasible_prediction_is_projected_onto_the_dynamics() -> None:
    fm, im = toy_pair()
    s0, pred = _feasible(fm, B=3, T1=6)
    noisy = pred + 0.1 * torch.randn(pred.shape, generator=torch.Generator().manual_seed(3))
    rect = rectify(noisy, s0, fm, im)
    # The rectified EE slots are always consistent with the rectified joints (feasible by construction).
    torch.testing.assert_close(rect.states[..., _EF], rect.states[..., _TH] @ fm.M.T.detach())


def test_fm_im_stay_frozen_and_gradient_options() -> None:
    fm, im = toy_pair()
    s0, pred = _feasible(fm, B=2, T1=4)
    pred = pred.clone().requires_grad_(True)
    detached = rectify(pred, s0, fm, im, stop_gradient=True)
    assert not detached.states.requires_grad
    live = rectify(pred, s0, fm, im, stop_gradient=False)
    live.states.sum().backward()
    assert pred.grad is not None and pred.grad.abs().sum() > 0
    assert fm.M.grad is None and im.M.grad is None
    assert fm.M.requires_grad and im.M.requires_grad  # restored afterwards
    assert fm.training and im.training


# ---------------------------------------------------------------- joint-keeping rectifications
WALL = 0.3  # rad: the toy's wall stops joint 0 here
TRACK = Tracking(dq_max=0.0625, tool_offset=0.105, repeats=20, tol=1e-4)


class WallFM(nn.Module):
    """Exact toy dynamics with a known wall: theta' = theta + clip(dtheta), joint 0 stopped at WALL."""

    def __init__(self) -> None:
        super().__init__()
        self.w = nn.Parameter(torch.zeros(1))  # something to freeze

    def predict_state(self, s: torch.Tensor, a: torch.Tensor) -> torch.Tensor:  # (..., 29), (..., 8)
        theta = s[..., _TH] + a[..., :7]
        theta = torch.cat([theta[..., :1].clamp(max=WALL), theta[..., 1:]], dim=-1)
        return torch.cat([theta, s[..., 7:]], dim=-1)


def _fk_path(theta: torch.Tensor) -> torch.Tensor:
    """(B, T-1, 29) raw TM output along ``theta`` (B, T-1, 7): EE from FK, magnet logit off."""
    xyz, quat = ee_pose(theta.double(), TRACK.tool_offset)
    pred = torch.zeros(*theta.shape[:-1], 29, dtype=torch.float64)
    pred[..., _TH], pred[..., _MGT] = theta.double(), -20.0
    pred[..., _EF] = torch.cat([xyz, quat], dim=-1)
    return pred


def _line(theta0_j0: float, theta1_j0: float, T1: int = 12) -> tuple[torch.Tensor, torch.Tensor]:
    """A start (1, 29) and a joint-space line (1, T1, 29) that sweeps joint 0 (and joint 1) in steps
    well below dq_max, so an exact FM reaches every waypoint in one step."""
    u = torch.linspace(0, 1, T1 + 2, dtype=torch.float64)[:, None]
    a, b = (
        torch.tensor([theta0_j0, 0.4, 0, -1.2, 0, 0.8, 0]),
        torch.tensor([theta1_j0, 0.7, 0, -1.2, 0, 0.8, 0]),
    )
    theta = (1 - u) * a + u * b  # (T1 + 2, 7)
    path = _fk_path(theta[None])
    s0 = path[:, 0].clone()
    s0[:, _MGT] = torch.sigmoid(s0[:, _MGT])  # a state: the magnet as a probability (~0)
    return s0, path[:, 1:-1]


def _expected(pred: torch.Tensor, theta: torch.Tensor) -> torch.Tensor:
    """``pred`` with its joints replaced by ``theta`` and its EE by their FK, mgt a probability."""
    out = _fk_path(theta)
    out[..., _MGT] = torch.sigmoid(pred[..., _MGT])
    return out


def test_joint_keeping_rectifications_leave_a_free_path_where_it_is() -> None:
    fm = WallFM().double()
    s0, pred = _line(-0.2, 0.2)  # joint 0 stays below the wall
    for mode in ("one_step", "fm_track"):
        rect = rectify_with(mode, pred, s0, fm, None, TRACK)
        torch.testing.assert_close(rect.states, _expected(pred, pred[..., _TH]), atol=1e-9, rtol=0)


def test_joint_keeping_rectifications_stop_a_colliding_path_at_the_wall() -> None:
    fm = WallFM().double()
    s0, pred = _line(0.0, 0.6)  # joint 0 runs into the wall at 0.3 and beyond
    stopped = pred[..., _TH].clone()
    stopped[..., 0] = stopped[..., 0].clamp(max=WALL)
    assert (stopped != pred[..., _TH]).any()  # the path does go through the wall
    for mode in ("one_step", "fm_track"):
        rect = rectify_with(mode, pred, s0, fm, None, TRACK)
        torch.testing.assert_close(rect.states, _expected(pred, stopped), atol=1e-9, rtol=0)
    # The paper's recursion is unchanged by the option.
    fm0, im0 = toy_pair()
    s1, p1 = _feasible(fm0, B=2, T1=5)
    torch.testing.assert_close(
        rectify_with("recursive", p1, s1, fm0, im0, None).states, rectify(p1, s1, fm0, im0).states
    )


def test_fm_tracking_catches_up_with_a_waypoint_beyond_one_step() -> None:
    fm = WallFM().double()
    s0, pred = _line(-0.9, 0.2, T1=4)  # joint-0 steps of 0.22 rad: 4 clipped FM steps each
    rect = rectify_with("fm_track", pred, s0, fm, None, TRACK)
    torch.testing.assert_close(rect.states, _expected(pred, pred[..., _TH]), atol=1e-9, rtol=0)
    one = rectify_with("one_step", pred, s0, fm, None, TRACK)  # one clipped step: it lags
    assert (one.states[..., 0] - pred[..., 0]).abs().max() > 0.1


def test_joint_keeping_rectifications_pass_gradients_only_to_the_proposal() -> None:
    fm = WallFM().double()
    s0, pred = _line(0.0, 0.6)
    pred = pred.clone().requires_grad_(True)
    for mode in ("one_step", "fm_track"):
        pred.grad = None
        assert not rectify_with(mode, pred, s0, fm, None, TRACK).states.requires_grad
        rectify_with(mode, pred, s0, fm, None, TRACK, stop_gradient=False).states.sum().backward()
        assert pred.grad is not None and torch.isfinite(pred.grad).all() and pred.grad.abs().sum() > 0
        assert fm.w.grad is None and fm.w.requires_grad


def test_unknown_rectification_and_missing_constants_are_errors() -> None:
    fm = WallFM().double()
    s0, pred = _line(0.0, 0.2)
    for mode, track in (("sideways", TRACK), ("fm_track", None)):
        try:
            rectify_with(mode, pred, s0, fm, None, track)
        except ValueError as exc:
            assert mode in str(exc)
        else:
            raise AssertionError(f"{mode} with {track} did not fail")


class WallGate(nn.Module):
    """An exact contact head for the toy wall: p = 1 where the commanded step would cross it."""

    def __init__(self) -> None:
        super().__init__()
        self.w = nn.Parameter(torch.zeros(1))

    def collision_logit(self, s: torch.Tensor, a: torch.Tensor) -> torch.Tensor:  # -> (B,)
        crosses = s[..., 0] + a[..., 0] > WALL + 1e-12
        return torch.where(crosses, 60.0, -60.0).to(s)


def test_contact_tracking_holds_the_arm_where_the_gate_says_it_would_touch() -> None:
    fm, gate = WallFM().double(), WallGate().double()
    for mode in ("contact_track", "contact_kin"):  # the toy FM is exact in free space: same result
        s0, free = _line(-0.2, 0.2)
        rect = rectify_with(mode, free, s0, fm, None, TRACK, contact=gate)
        torch.testing.assert_close(rect.states, _expected(free, free[..., _TH]), atol=1e-9, rtol=0)
        s0, pred = _line(0.0, 0.6)  # joint-0 waypoints 0.046 k: the last one before the wall is k = 6
        held = pred[..., _TH].clone()
        held[:, 6:] = held[:, 5]  # waypoint index 5 is k = 6; from then on the whole arm waits there
        rect = rectify_with(mode, pred, s0, fm, None, TRACK, contact=gate)
        torch.testing.assert_close(rect.states, _expected(pred, held), atol=1e-9, rtol=0)
    assert gate.w.requires_grad and gate.w.grad is None
    try:
        rectify_with("contact_track", pred, s0, fm, None, TRACK)
    except ValueError as exc:
        assert "contact head" in str(exc)
    else:
        raise AssertionError("contact_track without a contact head did not fail")
