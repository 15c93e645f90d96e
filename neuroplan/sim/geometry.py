"""Tool geometry shared by the PyBullet world and the pybullet-free collision checker."""

from __future__ import annotations

from neuroplan.config import SceneConfig

# PyBullet grows every URDF mesh (turned into its convex hull) and every URDF cylinder (turned into
# a convex polygon prism) by this collision margin (m).
BULLET_MESH_MARGIN = 0.001
# Extra growth (m) of every collision sphere beyond that margin: Bullet's GJK tolerance, rounding.
COVER_SAFETY = 0.0005
# Flange face of link 7 in its URDF frame (max z of ``meshes/link_7.stl`` is 0.04502 m).
FLANGE_FACE_Z = 0.045


def tool_offset(cfg: SceneConfig) -> float:
    """Distance (m) along the flange z axis from the link-7 URDF frame to the end-effector point."""
    return FLANGE_FACE_Z + cfg.tool_length
