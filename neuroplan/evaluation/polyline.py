"""Step lengths and turning angles of polylines: the one definition both the geometric metrics
(predicted EE paths) and the simulator metrics (executed EE paths) use.

The angle at an interior point is the paper's: 180° when the path goes straight on, 0° for a full
reversal, i.e. ``180° − (turn between the incoming and the outgoing segment)``. A point whose
incoming or outgoing segment is shorter than ``min_segment`` has no direction and no angle.
"""

from __future__ import annotations

import numpy as np


def step_lengths(path: np.ndarray) -> np.ndarray:
    """(..., M, 3) polyline(s) -> (..., M-1) segment lengths (empty when M < 2)."""
    path = np.asarray(path, dtype=np.float64)
    if path.shape[-2] < 2:
        return np.zeros((*path.shape[:-2], 0))
    return np.linalg.norm(np.diff(path, axis=-2), axis=-1)


def turning_angles(path: np.ndarray, min_segment: float) -> tuple[np.ndarray, np.ndarray]:
    """(..., M, 3) -> (angles in degrees (..., M-2), valid (..., M-2) bool); invalid angles are NaN."""
    path = np.asarray(path, dtype=np.float64)
    if path.shape[-2] < 3:
        empty = np.zeros((*path.shape[:-2], 0))
        return empty, empty.astype(bool)
    v = np.diff(path, axis=-2)  # (..., M-1, 3)
    n = np.linalg.norm(v, axis=-1)  # (..., M-1)
    valid = (n[..., :-1] >= min_segment) & (n[..., 1:] >= min_segment)
    u = v / np.maximum(n, np.finfo(float).tiny)[..., None]
    cos = np.clip((u[..., :-1, :] * u[..., 1:, :]).sum(-1), -1.0, 1.0)
    return np.where(valid, 180.0 - np.degrees(np.arccos(cos)), np.nan), valid


__all__ = ["step_lengths", "turning_angles"]
