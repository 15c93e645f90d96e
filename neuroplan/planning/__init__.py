"""Joint-space planning without pybullet: OMPL RRT-Connect, shortcutting, time parameterisation.

Everything here takes a validity callable ``is_valid(theta (7,)) -> bool`` (e.g.
``Scene.collision_free``) instead of a scene, so planning is testable on toy problems.
"""

from neuroplan.planning.interpolation import interpolate, resample
from neuroplan.planning.rrt import PlanResult, plan_rrt_connect
from neuroplan.planning.smoothing import (
    densify,
    edge_valid,
    path_length,
    path_valid,
    remove_collinear,
    shortcut,
    time_parameterise,
)

__all__ = [
    "PlanResult",
    "densify",
    "edge_valid",
    "interpolate",
    "path_length",
    "path_valid",
    "plan_rrt_connect",
    "remove_collinear",
    "resample",
    "shortcut",
    "time_parameterise",
]
