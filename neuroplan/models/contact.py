"""Contact head ``p(contact | s_t, a_t)``: does the commanded next configuration touch the box?

Issue 27: the FM's collision head, trained on D1's pushes into the box, marks "near the box" (0.91
along collision-free expert paths). This head is trained on PyBullet's robot-box distance of the
commanded configuration ``θ' = θ_t + clip(Δθ_t, ±dq_max)`` (label: within ``margin``), with many
configurations just beside the box (:mod:`neuroplan.training.contact`), so it rises only where the
robot meets the box.

Features (why: a box-frame view of where the links are makes contact a simple function to learn,
where raw angles make it a very wiggly one): the iiwa's collision-sphere centres
(:func:`neuroplan.sim.collision_check.robot_spheres`) at ``θ'`` by differentiable FK, in the box
frame, each with its distance to the box surface (0 inside). The head learns its own radii and how
close is contact. Rows without an obstacle get ``NO_CONTACT_LOGIT``.
"""

from __future__ import annotations

import numpy as np
import torch
from torch import Tensor, nn

from neuroplan.codec import ACTION, ACTION_DIM, STATE, STATE_DIM, has_obstacle, rotation_rows
from neuroplan.config import ContactConfig, SceneConfig
from neuroplan.models.kinematics import link_frames
from neuroplan.models.normalization import INPUT_STD_FLOOR, Normalizer, mlp
from neuroplan.sim.collision_check import robot_spheres

NO_CONTACT_LOGIT = -20.0
_TH, _DTH = STATE["theta"].slice, ACTION["dtheta"].slice
_OX, _OR = STATE["o_xyz"].slice, STATE["o_R"].slice


def _quat_matrix(q: Tensor) -> Tensor:
    """(..., 3, 3) rotations of quaternions ``q`` (..., 4) xyzw (normalised here)."""
    rows = rotation_rows(*torch.nn.functional.normalize(q, dim=-1).unbind(-1))
    return torch.stack([torch.stack(r, dim=-1) for r in rows], dim=-2)


class ContactHead(nn.Module):
    """``collision_logit(s (..., 29), a (..., 8)) -> (...,)`` logit of contact after the step."""

    kind = "contact"

    def __init__(self, cfg: ContactConfig, scene: SceneConfig) -> None:
        super().__init__()
        self.cfg, self.scene = cfg, scene
        sph = robot_spheres(scene)
        self.register_buffer("_link", torch.as_tensor(sph.link, dtype=torch.long), persistent=False)
        self.register_buffer("_centre", torch.as_tensor(sph.centre, dtype=torch.float32), persistent=False)
        self.register_buffer(
            "_half", torch.as_tensor(scene.obstacle_size, dtype=torch.float32) / 2, persistent=False
        )
        self.n_features = 4 * len(sph.link)
        self.in_norm = Normalizer(self.n_features)
        self.body, d = mlp(self.n_features, cfg.hidden, cfg.activation)
        self.out = nn.Linear(d, 1)

    def features(self, s: Tensor, a: Tensor) -> Tensor:
        """(N, 4 S) box-frame sphere centres (N, S, 3) and their box distances (N, S), flattened."""
        theta = s[:, _TH] + a[:, _DTH].clamp(-self.scene.dq_max, self.scene.dq_max)  # (N, 7)
        f = link_frames(theta)  # (N, 8, 4, 4)
        fl = f[:, self._link]  # (N, S, 4, 4)
        world = (fl[..., :3, :3] @ self._centre.to(s)[..., None]).squeeze(-1) + fl[..., :3, 3]  # (N, S, 3)
        rot = _quat_matrix(s[:, _OR])  # (N, 3, 3) box to world
        local = torch.einsum("nji,nsj->nsi", rot, world - s[:, None, _OX])  # (N, S, 3) in the box frame
        dist = (local.abs() - self._half.to(s)).clamp_min(0).norm(dim=-1)  # (N, S)
        return torch.cat([local.flatten(1), dist], dim=1)

    @torch.no_grad()
    def fit_normalization(self, s: np.ndarray, a: np.ndarray) -> ContactHead:
        """Feature statistics from the training split: ``s`` (N, 29), ``a`` (N, 8) with obstacles."""
        self.in_norm.fit(
            self.features(torch.as_tensor(s).float(), torch.as_tensor(a).float()), INPUT_STD_FLOOR
        )
        return self

    def collision_logit(self, s: Tensor, a: Tensor) -> Tensor:  # (..., 29), (..., 8) -> (...,)
        """Logit of contact (robot-box distance <= margin) at the commanded next configuration."""
        lead = s.shape[:-1]
        s2, a2 = s.reshape(-1, STATE_DIM), a.reshape(-1, ACTION_DIM)
        logit = self.out(self.body(self.in_norm(self.features(s2, a2)))).squeeze(-1)  # (N,)
        logit = torch.where(has_obstacle(s2), logit, torch.full_like(logit, NO_CONTACT_LOGIT))
        return logit.reshape(lead)

    def forward(self, s: Tensor, a: Tensor) -> Tensor:
        return self.collision_logit(s, a)


__all__ = ["NO_CONTACT_LOGIT", "ContactHead"]
