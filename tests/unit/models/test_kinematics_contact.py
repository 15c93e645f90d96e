"""Torch FK of the iiwa against PyBullet's, quaternion extraction, and the contact head's checkpoint."""

from __future__ import annotations

import numpy as np
import torch

from neuroplan.codec import THETA_LOWER, THETA_UPPER
from neuroplan.config import ContactConfig, SceneConfig
from neuroplan.models.checkpoint import load_checkpoint, save_checkpoint
from neuroplan.models.contact import ContactHead, build_contact
from neuroplan.models.kinematics import ee_pose, matrix_to_quat
from neuroplan.sim import Scene
from neuroplan.sim.geometry import tool_offset


def test_fk_matches_pybullet(scene: Scene) -> None:
    theta = np.random.default_rng(0).uniform(THETA_LOWER, THETA_UPPER, (30, 7))
    xyz, quat = ee_pose(torch.as_tensor(theta), tool_offset(scene.cfg))
    for i in range(len(theta)):
        p, q = scene.fk(theta[i])
        np.testing.assert_allclose(xyz[i].numpy(), p, atol=1e-6)
        assert 1 - abs(float(np.dot(q, quat[i].numpy()))) < 1e-9
        assert quat[i, 0] >= 0 or abs(float(quat[i, 0])) < 1e-12  # the state's ef_R sign: q . (1,0,0,0) >= 0


def test_quaternion_extraction_has_finite_gradients_at_awkward_rotations() -> None:
    angles = torch.tensor([0.0, np.pi, np.pi / 2, -np.pi], dtype=torch.float64, requires_grad=True)
    c, s = torch.cos(angles), torch.sin(angles)
    z, o = torch.zeros_like(c), torch.ones_like(c)
    rx = torch.stack([torch.stack(r, -1) for r in ([o, z, z], [z, c, -s], [z, s, c])], -2)  # about x
    q = matrix_to_quat(rx)
    np.testing.assert_allclose(q.detach().norm(dim=-1).numpy(), 1.0, atol=1e-12)
    np.testing.assert_allclose(q[1].detach().numpy(), [1, 0, 0, 0], atol=1e-7)  # pi about x
    q.sum().backward()
    assert torch.isfinite(angles.grad).all()


def test_contact_head_checkpoint_round_trip(tmp_path) -> None:
    cfg, scene = ContactConfig(hidden=[8]), SceneConfig()
    head = ContactHead(cfg, scene)
    s = torch.zeros(4, 29)
    s[:, 22:25] = torch.tensor([0.5, 0.0, 0.3])
    s[:, 25:29] = torch.tensor([0.0, 0.0, 0.0, 1.0])
    a = torch.zeros(4, 8)
    a[:, 1] = torch.linspace(-0.1, 0.1, 4)
    path = save_checkpoint(tmp_path / "c.pt", head, "contact", {"contact": cfg, "scene": scene}, {})
    again = load_checkpoint(path, "contact", build=build_contact)
    assert torch.equal(again.collision_logit(s, a), head.eval().collision_logit(s, a))
