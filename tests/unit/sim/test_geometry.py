"""Geometry helpers (neuroplan.sim.geometry)."""

from __future__ import annotations

import numpy as np

from neuroplan.sim.geometry import clamp


def test_clamp_gives_np_clips_doubles_nan_and_inf_included() -> None:
    x = np.random.default_rng(0).normal(0.0, 3.0, (5000, 7))
    x[::97, 3], x[::89, 2], x[::83, 1] = np.nan, np.inf, -0.0
    lo, hi = -np.arange(1, 8) / 2.0, np.arange(1, 8) / 2.0
    assert clamp(x, lo, hi).tobytes() == np.clip(x, lo, hi).tobytes()
    assert clamp(x, -0.1, 0.1).tobytes() == np.clip(x, -0.1, 0.1).tobytes()
