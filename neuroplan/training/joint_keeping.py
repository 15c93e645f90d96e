"""Rectifications that keep the proposal's joints (issue 27), beside the paper's recursion.

The paper's recursion (TM1-TM4 keep it) is :func:`neuroplan.training.rectification.rectify`. In it
the IM, which sees no θ, picks its own joint motion and its error compounds, so the recursive target
moves a free line as far as one through the box. These keep the proposal's joints:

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

The magnet command is 0 in all of them (a TM's intermediate states keep the magnet as it is).

They live apart from the recursion so that the paper's TM stages do not depend on the kinematics:
:func:`make_rectifier` builds the hook that ``phase_loss`` calls for a non-recursive variant.
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable
from dataclasses import dataclass

import torch
from torch import nn

from neuroplan.codec import ACTION_DIM, STATE
from neuroplan.config import EvalConfig, SceneConfig, VariantConfig
from neuroplan.models.kinematics import ee_pose
from neuroplan.models.tm import logits_to_probs
from neuroplan.sim.geometry import tool_offset
from neuroplan.training.rectification import Rectified, frozen, rectify

_TH, _EF, _EF_R = STATE["theta"].slice, STATE["ef_xyz"].slice, STATE["ef_R"].slice
Rectifier = Callable[[torch.Tensor, torch.Tensor, nn.Module, bool], Rectified]
RECTIFICATIONS = ("recursive", "one_step", "fm_track", "contact_track", "contact_kin")
STALL = 1e-4  # rad: a tracking step that moves the arm less than this settles the row


@dataclass(frozen=True)
class Tracking:
    """What the joint-keeping rectifications need from the scene and the executor."""

    dq_max: float  # rad: the simulator's per-step command limit (scene.dq_max)
    tool_offset: float  # m: link-7 frame to EE point (neuroplan.sim.geometry.tool_offset)
    repeats: int = 20  # fm_track: FM steps per waypoint at most (eval.max_repeats)
    tol: float = 0.02  # rad: fm_track: waypoint reached (eval.tol_cfg)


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


def make_rectifier(
    variant: VariantConfig, scene: SceneConfig, eval_cfg: EvalConfig, contact: nn.Module | None
) -> Rectifier:
    """``rectifier(pred_raw, s0, fm, stop_gradient) -> Rectified`` for ``variant.rectification``
    (the TM loss's hook for a joint-keeping target, :func:`neuroplan.training.tm_objectives.phase_loss`)."""
    track = tracking_constants(scene, eval_cfg, variant.track_repeats)
    mode = variant.rectification

    def rectifier(pred_raw: torch.Tensor, s0: torch.Tensor, fm: nn.Module, stop_gradient: bool) -> Rectified:
        return rectify_with(mode, pred_raw, s0, fm, None, track, stop_gradient, contact)

    return rectifier


__all__ = [
    "RECTIFICATIONS",
    "STALL",
    "Rectifier",
    "Tracking",
    "make_rectifier",
    "rectify_one_step",
    "rectify_tracking",
    "rectify_with",
    "tracking_constants",
]
