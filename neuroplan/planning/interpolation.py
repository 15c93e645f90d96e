"""Straight joint-space interpolation (the naive baseline) and fixed-count resampling."""

from __future__ import annotations

import numpy as np

from neuroplan.planning.smoothing import densify


def interpolate(
    start: np.ndarray,
    goal: np.ndarray,
    *,
    dq_max: float | None = None,
    n: int | None = None,
) -> np.ndarray:
    """Straight joint-space line ``start (7,) -> goal (7,)``, both endpoints included.

    Give exactly one of ``dq_max`` (rows spaced so ``|dtheta|_inf <= dq_max``: one env step per
    row, (L, 7)) or ``n`` (``n >= 2`` evenly spaced rows, (n, 7)). Keyword-only so a count is never
    mistaken for a step size.
    """
    if (dq_max is None) == (n is None):
        raise ValueError("interpolate: give exactly one of dq_max= or n=")
    start = np.asarray(start, dtype=np.float64)
    goal = np.asarray(goal, dtype=np.float64)
    if start.shape != goal.shape or start.ndim != 1:
        raise ValueError(
            f"interpolate: start/goal must be equal-length vectors, got {start.shape}, {goal.shape}"
        )
    if dq_max is not None:
        return densify(np.stack([start, goal]), dq_max)
    return resample(np.stack([start, goal]), int(n))


def resample(path: np.ndarray, n: int) -> np.ndarray:
    """Resample ``path`` (L, D) to ``n`` rows (n, D) evenly spaced in Euclidean arc length.

    Row 0 and row n-1 are the path's endpoints exactly. A zero-length path gives n copies.
    """
    if n < 2:
        raise ValueError("resample: n must be >= 2")
    path = np.asarray(path, dtype=np.float64)
    if path.ndim != 2 or len(path) == 0:
        raise ValueError(f"resample: expected an (L, D) path, got shape {path.shape}")
    if len(path) == 1:
        return np.repeat(path, n, axis=0)
    seg = np.linalg.norm(np.diff(path, axis=0), axis=1)  # (L-1,)
    cum = np.concatenate([[0.0], np.cumsum(seg)])  # (L,)
    if cum[-1] <= 0:
        return np.repeat(path[:1], n, axis=0)
    s = np.linspace(0.0, cum[-1], n)  # (n,)
    # Per-dimension linear interpolation in arc length; duplicate waypoints (zero-length
    # segments) are harmless because np.interp takes the right-most equal abscissa consistently.
    keep = np.concatenate([[True], seg > 0])
    cum_k, path_k = cum[keep], path[keep]
    out = np.stack([np.interp(s, cum_k, path_k[:, d]) for d in range(path.shape[1])], axis=1)
    out[0], out[-1] = path[0], path[-1]
    return out
