"""PyBullet scene of the KUKA iiwa with a magnet tool (the only package that imports pybullet).

The names below load lazily (PEP 562), so the pybullet-free modules of this package
(:mod:`~neuroplan.sim.collision_check`, :mod:`~neuroplan.sim.geometry`,
:mod:`~neuroplan.sim.iiwa_geometry`, :mod:`~neuroplan.sim.sphere_bounds`) import without pybullet.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from neuroplan.sim.sampling import sample_setup
    from neuroplan.sim.scene import Scene, Setup, StepResult

_LAZY = {
    "Scene": "neuroplan.sim.scene",
    "Setup": "neuroplan.sim.scene",
    "StepResult": "neuroplan.sim.scene",
    "sample_setup": "neuroplan.sim.sampling",
}
__all__ = ["Scene", "Setup", "StepResult", "sample_setup"]


def __getattr__(name: str) -> Any:
    if name not in _LAZY:
        raise AttributeError(f"module 'neuroplan.sim' has no attribute {name!r}")
    return getattr(importlib.import_module(_LAZY[name]), name)
