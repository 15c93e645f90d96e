"""Differentiable forward kinematics of the iiwa + magnet in torch (batched over any leading shape).

The joint origins and axes are the URDF's (:mod:`neuroplan.sim.iiwa_geometry`, the same constants the
sphere checker uses); the base stands at the world origin and the EE point is the link-7 frame moved
``tool_offset`` along its z axis (:func:`neuroplan.sim.geometry.tool_offset`), as PyBullet's magnet
link. Why it exists: a rectification that recomputes the EE from θ cannot let the EE drift away from
the joints (issue 27), and a collision head can read where the links are instead of raw angles.
"""

from __future__ import annotations

import numpy as np
import torch
from torch import Tensor

from neuroplan.codec import QUAT_REFERENCE
from neuroplan.sim.geometry import rpy_matrix
from neuroplan.sim.iiwa_geometry import JOINTS

N_JOINTS = len(JOINTS)
# (7, 4, 4) fixed origin transforms [R_rpy | xyz] of the joints, each in its parent link frame.
_ORIGINS = np.stack(
    [
        np.block([[rpy_matrix(rpy), np.asarray(xyz)[:, None]], [np.zeros((1, 3)), np.ones((1, 1))]])
        for xyz, rpy, _ in JOINTS
    ]
)
_EE_REF = torch.as_tensor(QUAT_REFERENCE["ef_R"], dtype=torch.float64)


def _rot_z(q: Tensor) -> Tensor:
    """(..., 4, 4) homogeneous rotations about z by ``q`` (...,) rad."""
    c, s = torch.cos(q), torch.sin(q)
    z, o = torch.zeros_like(q), torch.ones_like(q)
    rows = [[c, -s, z, z], [s, c, z, z], [z, z, o, z], [z, z, z, o]]
    return torch.stack([torch.stack(r, dim=-1) for r in rows], dim=-2)


def link_frames(theta: Tensor) -> Tensor:
    """(..., 8, 4, 4) world frames of links 0 (base, identity) .. 7 (flange) at ``theta`` (..., 7)."""
    origins = torch.as_tensor(_ORIGINS, dtype=theta.dtype, device=theta.device)
    f = torch.eye(4, dtype=theta.dtype, device=theta.device).expand(*theta.shape[:-1], 4, 4)
    out = [f]
    for i in range(N_JOINTS):
        f = f @ origins[i] @ _rot_z(theta[..., i])
        out.append(f)
    return torch.stack(out, dim=-3)


def matrix_to_quat(m: Tensor, ref: Tensor | None = None) -> Tensor:
    """(..., 4) unit quaternions xyzw of rotation matrices ``m`` (..., 3, 3), signed so ``q . ref >= 0``.

    All four of Shepperd's forms are computed and the best-conditioned one (largest square root) is
    picked per row, so the square roots never see a negative and gradients stay finite.
    """
    m00, m11, m22 = m[..., 0, 0], m[..., 1, 1], m[..., 2, 2]
    sq = torch.stack([1 + m00 - m11 - m22, 1 - m00 + m11 - m22, 1 - m00 - m11 + m22, 1 + m00 + m11 + m22], -1)
    r = torch.sqrt(sq.clamp_min(1e-12))  # (..., 4): 2|x|, 2|y|, 2|z|, 2|w| up to the clamp
    d21, d12 = m[..., 2, 1], m[..., 1, 2]
    d02, d20 = m[..., 0, 2], m[..., 2, 0]
    d10, d01 = m[..., 1, 0], m[..., 0, 1]
    cands = torch.stack(
        [
            torch.stack([r[..., 0] ** 2, d01 + d10, d02 + d20, d21 - d12], -1) / (2 * r[..., 0:1]),
            torch.stack([d01 + d10, r[..., 1] ** 2, d12 + d21, d02 - d20], -1) / (2 * r[..., 1:2]),
            torch.stack([d02 + d20, d12 + d21, r[..., 2] ** 2, d10 - d01], -1) / (2 * r[..., 2:3]),
            torch.stack([d21 - d12, d02 - d20, d10 - d01, r[..., 3] ** 2], -1) / (2 * r[..., 3:4]),
        ],
        dim=-2,
    )  # (..., 4 forms, 4)
    best = sq.argmax(-1)[..., None, None].expand(*sq.shape[:-1], 1, 4)
    q = torch.nn.functional.normalize(torch.gather(cands, -2, best).squeeze(-2), dim=-1)
    ref = (ref if ref is not None else _EE_REF).to(q)
    return torch.where((q * ref).sum(-1, keepdim=True) < 0, -q, q)


def ee_pose(theta: Tensor, tool_offset: float) -> tuple[Tensor, Tensor]:
    """EE point (..., 3) and flange quaternion xyzw (..., 4; the state's ef_R sign) at ``theta`` (..., 7)."""
    f = link_frames(theta)[..., -1, :, :]  # (..., 4, 4)
    xyz = f[..., :3, 3] + tool_offset * f[..., :3, 2]
    return xyz, matrix_to_quat(f[..., :3, :3])


__all__ = ["N_JOINTS", "ee_pose", "link_frames", "matrix_to_quat"]
