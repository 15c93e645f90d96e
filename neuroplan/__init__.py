"""neuroplan: self-supervised neural trajectory planning (KUKA iiwa, PyBullet).

``neuroplan.Planner`` / ``neuroplan.Plan`` (:mod:`neuroplan.planner`) are loaded on first use, so
that ``import neuroplan.<module>`` (every pipeline stage) does not import torch or pybullet.
"""

from __future__ import annotations

from typing import Any

__all__ = ["Plan", "Planner"]


def __getattr__(name: str) -> Any:
    if name in __all__:
        from neuroplan import planner

        return getattr(planner, name)
    raise AttributeError(f"module 'neuroplan' has no attribute {name!r}")
