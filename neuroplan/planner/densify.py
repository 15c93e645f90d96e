"""Densification of many paths at once, row for row what :func:`~neuroplan.planning.smoothing.densify`
gives each (the batched fast check of :func:`neuroplan.planner.checker.passing_proposals`)."""

from __future__ import annotations

import numpy as np


def densify_many(paths: np.ndarray, max_step: float) -> tuple[np.ndarray, np.ndarray]:
    """``(rows (R, D), counts (N,))``: :func:`~neuroplan.planning.smoothing.densify` of each of the
    ``paths`` (N, K, D), stacked, row for row and bit for bit the same (the same per-segment step
    counts and the same float operations, vectorised over all segments at once: per path, the loop
    of ``densify`` costs more than the check of its rows). ``counts[i]``: path i's rows."""
    n, k, d = paths.shape
    a, b = paths[:, :-1].reshape(-1, d), paths[:, 1:].reshape(-1, d)  # (N (K-1), D) segment ends
    per = _steps(a, b, max_step)  # (N (K-1),) rows each segment adds
    seg = np.repeat(np.arange(len(per)), per)  # segment of each added row
    ends = np.cumsum(per)
    k_in = np.arange(len(seg)) - np.repeat(ends - per, per) + 1  # 1..n within its segment
    frac = (k_in.astype(np.float64) / np.repeat(per, per).astype(np.float64))[:, None]
    added = a[seg] + (b[seg] - a[seg]) * frac
    last = k_in == np.repeat(per, per)
    added[last] = b[seg[last]]  # each segment ends exactly on its waypoint
    path_of = seg // max(k - 1, 1)
    counts = 1 + np.bincount(path_of, minlength=n) if len(seg) else np.ones(n, np.int64)
    first = np.concatenate([[0], np.cumsum(counts)[:-1]])  # row of each path's start
    rows = np.empty((int(counts.sum()), d))
    rows[first] = paths[:, 0]
    rest = np.ones(len(rows), dtype=bool)
    rest[first] = False
    rows[rest] = added  # path order: segments of path 0, then path 1, ...
    return rows, counts


def _steps(a: np.ndarray, b: np.ndarray, max_step: float) -> np.ndarray:
    """(M,) int: :func:`~neuroplan.planning.smoothing.segment_steps` of the M segments ``a -> b``
    (M, D), vectorised (its float operations, in the same order)."""
    span = np.abs(b - a).max(axis=1)  # (M,) rad, max-norm
    with np.errstate(divide="ignore", invalid="ignore"):
        n = np.ceil(span / max_step)
        n += span / n > max_step  # ceil() one short through rounding
    return np.where(span == 0.0, 0, n).astype(np.int64)


__all__ = ["densify_many"]
