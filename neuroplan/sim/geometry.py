"""Geometry shared by the PyBullet world, the pybullet-free collision checker and the generators."""

from __future__ import annotations

import numpy as np

from neuroplan.config import SceneConfig

# PyBullet grows every URDF mesh (turned into its convex hull) and every URDF cylinder (turned into
# a convex polygon prism) by this collision margin (m).
BULLET_MESH_MARGIN = 0.001
# Extra growth (m) of every collision sphere beyond that margin: Bullet's GJK tolerance, rounding.
COVER_SAFETY = 0.0005
# Flange face of link 7 in its URDF frame (max z of ``meshes/link_7.stl`` is 0.04502 m).
FLANGE_FACE_Z = 0.045
FLANGE_LINK = 6  # pybullet link index of lbr_iiwa_link_7
MAGNET_LINK = 7  # the fixed magnet link the world adds after it


def tool_offset(cfg: SceneConfig) -> float:
    """Distance (m) along the flange z axis from the link-7 URDF frame to the end-effector point."""
    return FLANGE_FACE_Z + cfg.tool_length


def rpy_matrix(rpy: tuple[float, float, float]) -> np.ndarray:
    """(3, 3) URDF fixed-axis roll-pitch-yaw rotation Rz(y) Ry(p) Rx(r)."""
    r, p, y = rpy
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    return rz @ ry @ rx


def clamp(x: np.ndarray, lo: np.ndarray | float, hi: np.ndarray | float) -> np.ndarray:
    """``np.clip(x, lo, hi)`` of ``x`` (..., 7): the same doubles (NaN included) without its Python
    wrapper (0.65 us against 1.5 us on a 7-vector; the generators clip several times a transition)."""
    return np.minimum(np.maximum(x, lo), hi)
