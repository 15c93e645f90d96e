"""Rectification of a predicted trajectory through the frozen FM/IM pair (SPEC §5, paper Sec. 3).

    s̃_0 = s_0
    for t = 1 .. T-1:   â_{t-1} = IM(s̃_{t-1}, reduce(ŝ_t));   s̃_t = FM.predict_state(s̃_{t-1}, â_{t-1})
    s̃_T = s_T

The recursion is batched over trajectories and loops over time only. The FM/IM are frozen: no gradient
ever reaches their parameters. With ``stop_gradient=True`` (default) the whole recursion runs without
autograd and the result is a constant target; with ``False`` gradients flow through the IM/FM *inputs*
back into ``ŝ`` (and therefore into the TM), still not into the FM/IM weights.

That recursion is the paper's (TM1-TM4 keep it). Two rectifications that keep the proposal's joints
(issue 27: the IM, which sees no θ, picks its own joint motion and its error compounds, so the
recursive target moves a free line as far as one through the box):

* ``one_step``: ``s̃_t = FM(ŝ_{t-1}, [clip(θ̂_t − θ̂_{t-1}, ±dq_max), 0])`` with ``ŝ_0 = s_0``: every
  step starts from the proposal's own state, so nothing compounds; the EE follows θ̃ by FK.
* ``fm_track``: the FM alone tracks the proposal as Cfg execution does: per waypoint up to
  ``repeats`` FM steps with the command ``clip(θ̂_t − θ̃, ±dq_max)`` (a row stops once it is within
  ``tol`` of the waypoint), and the EE pose of every FM step recomputed from θ̃ by differentiable FK,
  so it cannot drift from the joints. An IM that saw θ' would have the answer ``θ' − θ`` in its
  input; this is that IM, written out.
* ``contact_track``: ``fm_track`` with every FM step's joint change scaled by ``1 − p(contact)`` of
  the contact head (:mod:`neuroplan.models.contact`): the tracked arm stops where the head says the
  commanded configuration would touch the box, as the simulator's arm stops at it.
* ``contact_kin``: ``contact_track`` with the commanded step realised exactly where the head sees
  no contact (``θ' = θ + (1 − p) clip(θ̂_t − θ, ±dq_max)``): the FM's θ head is left out, because
  on free steps it predicts the position controller's lag, which tracking turns into a 2.6 cm
  offset of free lines (docs/EXPERIMENTS.md).

The magnet command is 0 in both (a TM's intermediate states keep the magnet as it is).
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator
from dataclasses import dataclass

import torch
from torch import nn

from neuroplan.codec import ACTION_DIM, REDUCED_INDEX, STATE
from neuroplan.config import EvalConfig, SceneConfig
from neuroplan.models.kinematics import ee_pose
from neuroplan.models.tm import logits_to_probs
from neuroplan.sim.geometry import tool_offset

_REDUCED = torch.as_tensor(REDUCED_INDEX, dtype=torch.long)
_TH, _EF, _EF_R = STATE["theta"].slice, STATE["ef_xyz"].slice, STATE["ef_R"].slice
RECTIFICATIONS = ("recursive", "one_step", "fm_track", "contact_track", "contact_kin")
STALL = 1e-4  # rad: a tracking step that moves the arm less than this settles the row


@dataclass(frozen=True)
class Tracking:
    """What the joint-keeping rectifications need from the scene and the executor."""

    dq_max: float  # rad: the simulator's per-step command limit (scene.dq_max)
    tool_offset: float  # m: link-7 frame to EE point (neuroplan.sim.geometry.tool_offset)
    repeats: int = 20  # fm_track: FM steps per waypoint at most (eval.max_repeats)
    tol: float = 0.02  # rad: fm_track: waypoint reached (eval.tol_cfg)


@dataclass(frozen=True)
class Rectified:
    """Rectification output; the fixed endpoints are *not* included (they are ``s_0`` and ``s_T``)."""

    states: torch.Tensor  # (B, T-1, 29) s̃_1 .. s̃_{T-1}, mgt a probability
    actions: torch.Tensor  # (B, T-1, 8) â_0 .. â_{T-2}

    def full(self, s0: torch.Tensor, sT: torch.Tensor) -> torch.Tensor:
        """(B, T+1, 29): ``s_0``, the rectified intermediate states, ``s_T``."""
        s0, sT = s0.to(self.states), sT.to(self.states)
        return torch.cat([s0[:, None], self.states, sT[:, None]], dim=1)


@contextlib.contextmanager
def frozen(*modules: nn.Module) -> Iterator[None]:
    """Eval mode and ``requires_grad=False`` on the modules' parameters; restored afterwards."""
    saved = [(m, m.training, [(p, p.requires_grad) for p in m.parameters()]) for m in modules]
    try:
        for m in modules:
            m.eval()
            for p in m.parameters():
                p.requires_grad_(False)
        yield
    finally:
        for m, training, flags in saved:
            m.train(training)
            for p, flag in flags:
                p.requires_grad_(flag)


def rectify(
    pred_raw: torch.Tensor,
    s0: torch.Tensor,
    fm: nn.Module,
    im: nn.Module,
    stop_gradient: bool = True,
) -> Rectified:
    """Rectify ``pred_raw`` (B, T-1, 29; TM output, mgt a logit) starting from ``s0`` (B, 29).

    The IM only sees the *reduced* predicted state (theta and mgt removed), so the mgt conversion does
    not change the result today; it is done anyway so the IM would never see a logit if the reduced
    layout ever changed.
    """
    dtype = next(fm.parameters()).dtype
    pred = logits_to_probs(pred_raw).to(dtype)  # (B, T-1, 29)
    target = pred.detach() if stop_gradient else pred
    reduced = target[..., _REDUCED.to(pred.device)]  # (B, T-1, 21)
    s_prev = s0.to(device=pred.device, dtype=dtype)  # (B, 29)
    states, actions = [], []
    grad_ctx = torch.no_grad() if stop_gradient else contextlib.nullcontext()
    with frozen(fm, im), grad_ctx:
        for t in range(pred.shape[1]):
            a = im(s_prev, reduced[:, t])  # (B, 8)
            s_prev = fm.predict_state(s_prev, a)  # (B, 29)
            actions.append(a)
            states.append(s_prev)
    return Rectified(torch.stack(states, dim=1), torch.stack(actions, dim=1))


def tracking_constants(scene: SceneConfig, eval_cfg: EvalConfig, repeats: int = 0) -> Tracking:
    """The :class:`Tracking` of a scene and the executor's Cfg-mode settings; ``repeats`` > 0
    caps the FM steps per waypoint below ``eval.max_repeats`` (training: each is an FM call)."""
    n = min(repeats, eval_cfg.max_repeats) if repeats > 0 else eval_cfg.max_repeats
    return Tracking(scene.dq_max, tool_offset(scene), n, eval_cfg.tol_cfg)


def _with_fk(s: torch.Tensor, tool_offset: float) -> torch.Tensor:
    """``s`` (B, 29) with its EE pose recomputed from its θ (out of place)."""
    xyz, quat = ee_pose(s[:, _TH], tool_offset)
    return torch.cat([s[:, : _EF.start], xyz.to(s), quat.to(s), s[:, _EF_R.stop :]], dim=-1)


def _command(dtheta: torch.Tensor, dq_max: float) -> torch.Tensor:
    """(B, 8) action: the joint step clipped to ``±dq_max``, magnet unchanged."""
    a = torch.zeros(*dtheta.shape[:-1], ACTION_DIM, dtype=dtheta.dtype, device=dtheta.device)
    a[..., :7] = dtheta.clamp(-dq_max, dq_max)
    return a


def rectify_one_step(
    pred_raw: torch.Tensor, s0: torch.Tensor, fm: nn.Module, track: Tracking, stop_gradient: bool = True
) -> Rectified:
    """One FM step from each proposal state ``ŝ_{t-1}`` (``ŝ_0 = s0``) towards ``θ̂_t``; (B, T-1, 29)."""
    dtype = next(fm.parameters()).dtype
    pred = logits_to_probs(pred_raw).to(dtype)
    src = pred.detach() if stop_gradient else pred
    prev = torch.cat([s0.to(src)[:, None], src[:, :-1]], dim=1)  # (B, T-1, 29) ŝ_0 .. ŝ_{T-2}
    prev = _with_fk(prev.reshape(-1, prev.shape[-1]), track.tool_offset).reshape(prev.shape)
    a = _command(src[..., _TH] - prev[..., _TH], track.dq_max)  # (B, T-1, 8)
    grad_ctx = torch.no_grad() if stop_gradient else contextlib.nullcontext()
    with frozen(fm), grad_ctx:  # as (B (T-1), ...) rows: an FM is asked row by row
        nxt = fm.predict_state(prev.reshape(-1, prev.shape[-1]), a.reshape(-1, a.shape[-1]))
        nxt = _with_fk(nxt, track.tool_offset).reshape(prev.shape)  # (B, T-1, 29)
    return Rectified(nxt, a)


class _Kinematic(nn.Module):
    """``θ' = θ + a_θ``, everything else copied: the free-space step of ``contact_kin``."""

    def __init__(self) -> None:
        super().__init__()
        self.unused = nn.Parameter(torch.zeros(()))  # frozen() and the dtype read a parameter

    def predict_state(self, s: torch.Tensor, a: torch.Tensor) -> torch.Tensor:  # (B, 29), (B, 8)
        return torch.cat([s[:, _TH] + a[:, :7], s[:, _TH.stop :]], dim=-1)


def _track_waypoint(
    s: torch.Tensor, goal: torch.Tensor, fm: nn.Module, track: Tracking, gate: nn.Module | None
) -> tuple[torch.Tensor, torch.Tensor]:
    """Up to ``track.repeats`` FM steps of ``s`` (B, 29) towards the joints ``goal`` (B, 7); a row
    stops once within ``track.tol`` or once a step moves it less than ``STALL`` (the FM is
    deterministic: from an unchanged state the next step is the same one). -> (state, last command)."""
    a = _command(goal - s[:, _TH], track.dq_max)
    done = (goal - s[:, _TH]).abs().amax(-1, keepdim=True) < track.tol  # (B, 1)
    for _ in range(track.repeats):
        if bool(done.all()):
            break
        a = _command(goal - s[:, _TH], track.dq_max)
        nxt = fm.predict_state(s, a)
        if gate is not None:
            free = 1.0 - torch.sigmoid(gate.collision_logit(s, a))[:, None]  # (B, 1)
            nxt = torch.cat([s[:, _TH] + free * (nxt[:, _TH] - s[:, _TH]), nxt[:, _TH.stop :]], dim=-1)
        step = torch.where(done, s, _with_fk(nxt, track.tool_offset))  # a settled row waits
        moved = (step[:, _TH] - s[:, _TH]).abs().amax(-1, keepdim=True)
        s = step
        done = done | (moved < STALL) | ((goal - s[:, _TH]).abs().amax(-1, keepdim=True) < track.tol)
    return s, a


def rectify_tracking(
    pred_raw: torch.Tensor,
    s0: torch.Tensor,
    fm: nn.Module,
    track: Tracking,
    stop_gradient: bool = True,
    gate: nn.Module | None = None,
) -> Rectified:
    """The FM tracking the proposal's θ̂ waypoint by waypoint (FK EE); states (B, T-1, 29) are where
    the tracked arm ends at each waypoint, actions (B, T-1, 8) the last command sent to it.

    ``gate`` (``contact_track``): a contact head; each FM step's joint change is scaled by
    ``1 − p(contact | s̃, a)``, so the tracked arm stops where the head says it would touch the box."""
    dtype = next(fm.parameters()).dtype
    pred = logits_to_probs(pred_raw).to(dtype)
    src = pred.detach() if stop_gradient else pred
    s = _with_fk(s0.to(src), track.tool_offset)  # (B, 29)
    states, actions = [], []
    grad_ctx = torch.no_grad() if stop_gradient else contextlib.nullcontext()
    with frozen(fm), grad_ctx:
        for t in range(src.shape[1]):
            s, a = _track_waypoint(s, src[:, t, _TH], fm, track, gate)
            states.append(s)
            actions.append(a)
    return Rectified(torch.stack(states, dim=1), torch.stack(actions, dim=1))


def rectify_with(
    mode: str,
    pred_raw: torch.Tensor,
    s0: torch.Tensor,
    fm: nn.Module,
    im: nn.Module | None,
    track: Tracking | None,
    stop_gradient: bool = True,
    contact: nn.Module | None = None,
) -> Rectified:
    """Dispatch on ``mode`` (one of :data:`RECTIFICATIONS`); ``recursive`` needs the IM, the others
    the ``track`` constants, ``contact_track`` the contact head too."""
    if mode == "recursive":
        if im is None:
            raise ValueError("recursive rectification needs the IM")
        return rectify(pred_raw, s0, fm, im, stop_gradient)
    if mode not in RECTIFICATIONS:
        raise ValueError(f"unknown rectification {mode!r}; use one of {', '.join(RECTIFICATIONS)}")
    if track is None:
        raise ValueError(f"{mode} rectification needs the tracking constants (dq_max, tool offset)")
    if mode == "one_step":
        return rectify_one_step(pred_raw, s0, fm, track, stop_gradient)
    gated = mode in ("contact_track", "contact_kin")
    if gated and contact is None:
        raise ValueError(f"{mode} rectification needs the contact head")
    gate = contact if gated else None
    model = _Kinematic().to(next(fm.parameters())) if mode == "contact_kin" else fm
    with frozen(*([gate] if gate is not None else [])):
        return rectify_tracking(pred_raw, s0, model, track, stop_gradient, gate)


__all__ = [
    "RECTIFICATIONS",
    "Rectified",
    "Tracking",
    "frozen",
    "rectify",
    "rectify_one_step",
    "rectify_tracking",
    "rectify_with",
    "tracking_constants",
]
