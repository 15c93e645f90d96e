"""Contact head ``p(contact | s_t, a_t)``: does the commanded next configuration touch the box?

Issue 27: the FM's collision head, trained on D1's pushes into the box, marks "near the box" (0.91
along collision-free expert paths). This head is trained on PyBullet's robot-box distance of the
commanded configuration ``θ' = θ_t + clip(Δθ_t, ±dq_max)`` (label: within ``margin``), with many
configurations just beside the box (:mod:`neuroplan.training.contact`), so it rises only where the
robot meets the box.

Structure (why: a box-frame view of where the links are makes contact a simple function to learn,
where raw angles make it a very wiggly one, and a head over all links at once did not carry over to
box poses it had not seen): the iiwa's collision-sphere centres
(:func:`neuroplan.sim.collision_check.robot_spheres`) at ``θ'`` by differentiable FK, in the box
frame. Per sphere, one small MLP shared by all spheres reads ``(|x|, |y|, |z|, distance to the box
surface)`` (the box is symmetric in its own frame) and adds the sphere's own learned bias; the
head's logit is the log-sum-exp over the spheres (a soft maximum: the robot touches the box where
any of its parts does). So the head learns per part how close is contact, and a part it has seen
touch the box on one side carries over to the others. Rows without an obstacle get
``NO_CONTACT_LOGIT``.
"""

from __future__ import annotations

import math

import numpy as np
import torch
from torch import Tensor, nn

from neuroplan.codec import ACTION, ACTION_DIM, STATE, STATE_DIM, has_obstacle, rotation_rows
from neuroplan.config import ContactConfig, SceneConfig
from neuroplan.models.kinematics import link_frames
from neuroplan.models.normalization import INPUT_STD_FLOOR, Normalizer, mlp
from neuroplan.sim.collision_check import robot_spheres

NO_CONTACT_LOGIT = -20.0
PER_SPHERE = 4  # features per sphere
INIT_P = 0.1  # the untrained head's probability: contacts are the minority
_TH, _DTH = STATE["theta"].slice, ACTION["dtheta"].slice
_OX, _OR = STATE["o_xyz"].slice, STATE["o_R"].slice


def _quat_matrix(q: Tensor) -> Tensor:
    """(..., 3, 3) rotations of quaternions ``q`` (..., 4) xyzw (normalised here)."""
    rows = rotation_rows(*torch.nn.functional.normalize(q, dim=-1).unbind(-1))
    return torch.stack([torch.stack(r, dim=-1) for r in rows], dim=-2)


class BoxFrameSpheres(nn.Module):
    """The iiwa's collision-sphere centres at the commanded next configuration, in the box's frame.

    ``box_frame(s (N, 29), a (N, 8)) -> (N, S, 3)``: ``|x|, |y|, |z|`` of each sphere centre in the
    frame of the state's box (the box is symmetric there), by differentiable FK; the geometry the
    contact head and the distance head (:mod:`neuroplan.models.distance`) read.
    """

    def __init__(self, scene: SceneConfig) -> None:
        super().__init__()
        self.scene = scene
        sph = robot_spheres(scene)
        self.register_buffer("_link", torch.as_tensor(sph.link, dtype=torch.long), persistent=False)
        self.register_buffer("_centre", torch.as_tensor(sph.centre, dtype=torch.float32), persistent=False)
        self.register_buffer(
            "_half", torch.as_tensor(scene.obstacle_size, dtype=torch.float32) / 2, persistent=False
        )
        self.n_spheres = len(sph.link)

    def box_frame(self, s: Tensor, a: Tensor) -> Tensor:
        """(N, S, 3) absolute box-frame coordinates of the sphere centres at ``θ + clip(Δθ)``."""
        theta = s[:, _TH] + a[:, _DTH].clamp(-self.scene.dq_max, self.scene.dq_max)  # (N, 7)
        f = link_frames(theta)  # (N, 8, 4, 4)
        fl = f[:, self._link]  # (N, S, 4, 4)
        world = (fl[..., :3, :3] @ self._centre.to(s)[..., None]).squeeze(-1) + fl[..., :3, 3]  # (N, S, 3)
        rot = _quat_matrix(s[:, _OR])  # (N, 3, 3) box to world
        return torch.einsum("nji,nsj->nsi", rot, world - s[:, None, _OX]).abs()  # (N, S, 3)


class ContactHead(BoxFrameSpheres):
    """``collision_logit(s (..., 29), a (..., 8)) -> (...,)`` logit of contact after the step."""

    kind = "contact"

    def __init__(self, cfg: ContactConfig, scene: SceneConfig) -> None:
        super().__init__(scene)
        self.cfg = cfg
        self.n_features = PER_SPHERE
        self.in_norm = Normalizer(PER_SPHERE)
        self.body, d = mlp(PER_SPHERE, cfg.hidden, cfg.activation)
        self.out = nn.Linear(d, 1)
        # Start at p ~ INIT_P whatever the configuration: the log-sum-exp of S equal logits adds log S.
        self.sphere_bias = nn.Parameter(torch.full((self.n_spheres,), -math.log(self.n_spheres)))
        nn.init.constant_(self.out.bias, math.log(INIT_P / (1 - INIT_P)))

    def features(self, s: Tensor, a: Tensor) -> Tensor:
        """(N, S, 4): per sphere its box-frame centre's ``|x|, |y|, |z|`` and its distance to the box."""
        local = self.box_frame(s, a)  # (N, S, 3)
        dist = (local - self._half.to(s)).clamp_min(0).norm(dim=-1)  # (N, S)
        return torch.cat([local, dist[..., None]], dim=-1)

    @torch.no_grad()
    def fit_normalization(self, s: np.ndarray, a: np.ndarray) -> ContactHead:
        """Feature statistics from the training split: ``s`` (N, 29), ``a`` (N, 8) with obstacles."""
        feats = self.features(torch.as_tensor(s).float(), torch.as_tensor(a).float())  # (N, S, 4)
        self.in_norm.fit(feats.reshape(-1, PER_SPHERE), INPUT_STD_FLOOR)
        return self

    def collision_logit(self, s: Tensor, a: Tensor) -> Tensor:  # (..., 29), (..., 8) -> (...,)
        """Logit of contact (robot-box distance <= margin) at the commanded next configuration."""
        lead = s.shape[:-1]
        s2, a2 = s.reshape(-1, STATE_DIM), a.reshape(-1, ACTION_DIM)
        per = (
            self.out(self.body(self.in_norm(self.features(s2, a2)))).squeeze(-1) + self.sphere_bias
        )  # (N, S)
        logit = torch.logsumexp(per, dim=-1)  # (N,)
        logit = torch.where(has_obstacle(s2), logit, torch.full_like(logit, NO_CONTACT_LOGIT))
        return logit.reshape(lead)

    def forward(self, s: Tensor, a: Tensor) -> Tensor:
        return self.collision_logit(s, a)


def build_contact(cfg: dict) -> ContactHead:
    """The checkpoint builder of kind ``"contact"``: ``cfg`` is ``{"contact": ..., "scene": ...}``
    (``load_checkpoint(path, "contact", build=build_contact)``)."""
    from neuroplan.config import build

    return ContactHead(
        build(ContactConfig, cfg["contact"], "contact"), build(SceneConfig, cfg["scene"], "scene")
    )


__all__ = ["NO_CONTACT_LOGIT", "BoxFrameSpheres", "ContactHead", "build_contact"]
