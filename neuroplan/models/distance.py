"""Distance head ``d̂(s_t, a_t)``: how far the commanded next configuration is from the box, in metres.

Why (issue 26): a collision term that only says "less contact probability along this path" has no
direction. The contact head (:mod:`neuroplan.models.contact`) is ~0 a few cm from the box and ~1 in
it, so a TM gets no gradient until a waypoint touches the box and then one that pulls it off its
way (``tm6a_contact``: c 74 %). The FM's head is smooth "near a box" but not where the box is. This
head regresses the robot-box distance itself, so its gradient points away from the box on every
waypoint near it.

Structure: the iiwa's collision spheres in the box frame by differentiable FK
(:class:`neuroplan.models.contact.BoxFrameSpheres`); per sphere the *signed* distance of its centre
to the box, ``sd(c) = |max(|c| − h, 0)| + min(max_k(|c_k| − h_k), 0)`` (negative inside, so a
waypoint deep in the box still has a direction out), minus a learned radius per sphere; the robot's
distance is a soft minimum over the spheres (temperature :data:`SOFTMIN_M`):

    d̂ = −τ log Σ_s exp(−(sd(c_s) − r_s) / τ)

The radii start at the checker's conservative ones and are fitted to PyBullet's robot-box distance of
the robot's own configurations (:mod:`neuroplan.training.distance`): self-supervised, no expert.

As a collision head (``collision_logit``, what a TM's ``L_col`` averages through a sigmoid) it has
one of two costs (:data:`COSTS`, recorded in its checkpoint):

- ``soft``: the logit ``(BAND_M − d̂) / SOFT_M``: p = 0.5 at :data:`BAND_M` from the box, ~0.12 at
  7 cm, ~0.82 in contact, a slope over about ±10 cm, always along the distance's gradient;
- ``hinge``: ``p = clip((CLEAR_M − d̂) / HINGE_DEPTH_M, ε, 1 − ε)`` passed as its logit, so the
  sigmoid gives back a hinge: zero (and no gradient) beyond the planner's 2 cm clearance, rising
  linearly inside it and in the box, without saturating. Why: with ``soft`` and the query's box
  (:mod:`neuroplan.training.query_box`) a TM also pays for approaching a goal that lies a few cm
  from the box, and its plans stopped reaching it (``tm6a_distance_q``: m 3 %).

Rows without an obstacle get ``NO_CONTACT_LOGIT``.
"""

from __future__ import annotations

import torch
from torch import Tensor, nn

from neuroplan.codec import ACTION_DIM, STATE_DIM, has_obstacle
from neuroplan.config import SceneConfig, build
from neuroplan.models.contact import NO_CONTACT_LOGIT, BoxFrameSpheres
from neuroplan.sim.collision_check import robot_spheres

SOFTMIN_M = 0.005  # soft-minimum temperature over spheres (m): ~the nearest sphere's distance
BAND_M = 0.03  # distance at which the collision probability is one half (m)
SOFT_M = 0.02  # width of the probability's transition (m): a slope over about ±10 cm
DISTANCE_CAP_M = 0.15  # distances are regressed up to this (m); farther is "far"
CLEAR_M = 0.02  # hinge cost: zero beyond this distance (m), the planner's clearance
HINGE_DEPTH_M = 0.10  # hinge cost: 1 at this depth below CLEAR_M (m)
HINGE_EPS = 1e-6  # the hinge's probability is kept inside (eps, 1 - eps) so it has a finite logit
COSTS = ("soft", "hinge")


def signed_box_distance(local: Tensor, half: Tensor) -> Tensor:
    """(...,) signed distance of points ``local`` (..., 3) (box frame, absolute) to a box of
    half-extents ``half`` (3,): positive outside, negative inside."""
    q = local - half
    outside = q.clamp_min(0).norm(dim=-1)
    inside = q.max(dim=-1).values.clamp_max(0)
    return outside + inside


class DistanceHead(BoxFrameSpheres):
    """``distance(s (..., 29), a (..., 8)) -> (...,)`` metres; ``collision_logit`` from it."""

    kind = "distance"

    def __init__(self, scene: SceneConfig, cost: str = "soft") -> None:
        super().__init__(scene)
        if cost not in COSTS:
            raise ValueError(f"distance head cost {cost!r}: use one of {', '.join(COSTS)}")
        self.cost = cost
        radius = torch.as_tensor(robot_spheres(scene).radius, dtype=torch.float32)
        self.radius = nn.Parameter(radius.clone())  # (S,) learned; starts at the checker's

    def distance(self, s: Tensor, a: Tensor) -> Tensor:  # (..., 29), (..., 8) -> (...,)
        """Predicted robot-box distance (m) at the commanded next configuration; +inf-like
        (:data:`DISTANCE_CAP_M`) without an obstacle."""
        lead = s.shape[:-1]
        s2, a2 = s.reshape(-1, STATE_DIM), a.reshape(-1, ACTION_DIM)
        per = signed_box_distance(self.box_frame(s2, a2), self._half.to(s2)) - self.radius  # (N, S)
        d = -SOFTMIN_M * torch.logsumexp(-per / SOFTMIN_M, dim=-1)  # (N,)
        d = torch.where(has_obstacle(s2), d, torch.full_like(d, DISTANCE_CAP_M))
        return d.reshape(lead)

    def collision_logit(self, s: Tensor, a: Tensor) -> Tensor:  # (..., 29), (..., 8) -> (...,)
        """The ``soft`` or ``hinge`` cost's logit (module docstring); ``NO_CONTACT_LOGIT`` without an
        obstacle."""
        d = self.distance(s, a)
        if self.cost == "soft":
            logit = (BAND_M - d) / SOFT_M
        else:
            p = ((CLEAR_M - d) / HINGE_DEPTH_M).clamp(HINGE_EPS, 1 - HINGE_EPS)
            logit = torch.log(p) - torch.log1p(-p)
        return torch.where(has_obstacle(s), logit, torch.full_like(logit, NO_CONTACT_LOGIT))

    def forward(self, s: Tensor, a: Tensor) -> Tensor:
        return self.distance(s, a)


def build_distance(cfg: dict) -> DistanceHead:
    """The checkpoint builder of kind ``"distance"``: ``cfg`` is ``{"scene": ..., "cost": ...}``
    (no ``cost``: ``soft``, the first heads')."""
    return DistanceHead(build(SceneConfig, cfg["scene"], "scene"), cfg.get("cost", "soft"))


__all__ = [
    "BAND_M",
    "CLEAR_M",
    "COSTS",
    "DISTANCE_CAP_M",
    "SOFTMIN_M",
    "SOFT_M",
    "DistanceHead",
    "build_distance",
    "signed_box_distance",
]
