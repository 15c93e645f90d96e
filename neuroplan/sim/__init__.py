"""PyBullet scene of the KUKA iiwa with a magnet tool (the only package that imports pybullet)."""

from neuroplan.sim.sampling import sample_setup
from neuroplan.sim.scene import Scene, Setup, StepResult

__all__ = ["Scene", "Setup", "StepResult", "sample_setup"]
