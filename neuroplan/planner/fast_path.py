"""The hybrid planner's fast path for a batch of queries: every proposal checked in one pass.

:meth:`HybridPlanner.solve` with ``fast=True`` checks one query's start, proposal and goal densely
and returns that polyline as it is (``ok_proposal``) when every row passes. Asked query by query,
most of that check's time is the numpy checker's per-call overhead, not its work (a dense
polyline has a few hundred rows; the sphere model takes ~1 us a row). :func:`passing_proposals`
asks the same question of N queries at once:

1. **rows** -- each eligible query's polyline (start, clipped proposal, goal) is densified at
   ``CHECK_STEP`` exactly as the single check does; all rows are stacked, each tagged with its query.
2. **box** -- one sphere pass over all rows, each row against its own query's box
   (:meth:`SphereChecker.bounds`): surely clear, surely too close, or undecided; PyBullet decides the
   undecided rows with their query's setup loaded (the tiers of
   :meth:`SphereChecker.tiered_validity`, compared in the same float32, so the verdicts are the same).
3. **table**, then **self contact** (:class:`~neuroplan.planner.self_check.SelfContact`) on the
   rows still valid, in one call each.

A query passes when all its rows do. Only queries whose two ends lie outside the clearance are
eligible: an end inside it changes the required distance
near that end (the funnel of :mod:`neuroplan.planner.checker`), which the per-query path handles.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from neuroplan.codec import THETA_LOWER, THETA_UPPER
from neuroplan.planning.hybrid import CHECK_STEP

if TYPE_CHECKING:
    from neuroplan.planner.checker import HybridPlanner
    from neuroplan.sim import Scene, Setup


def polyline(setup: Setup, proposal: np.ndarray) -> np.ndarray:
    """(K + 2, 7) start, ``proposal`` (K, 7) clipped to the joint limits, goal: what the fast check
    checks and what an ``ok_proposal`` plan returns."""
    inner = np.clip(np.asarray(proposal, dtype=np.float64).reshape(-1, 7), THETA_LOWER, THETA_UPPER)
    return np.vstack([setup.theta0, inner, setup.theta_goal])


def eligible(planner: HybridPlanner, scene: Scene, setups: list[Setup], proposals: np.ndarray) -> np.ndarray:
    """(N,) bool: finite proposals (N, K, 7) whose setup has no box or both ends farther than the
    clearance from it (the spheres' lower bound, one call for all ends; PyBullet's distance where
    the spheres cannot tell, as :mod:`neuroplan.planner.checker` decides whether to use a funnel)."""
    ok = np.all(np.isfinite(proposals.reshape(len(setups), -1)), axis=1)
    boxed = [i for i, s in enumerate(setups) if s.has_obstacle and ok[i]]
    if boxed:
        ends = np.vstack([np.stack([setups[i].theta0, setups[i].theta_goal]) for i in boxed])  # (2B, 7)
        xyz = np.repeat(np.stack([setups[i].obstacle_xyz for i in boxed]), 2, axis=0)
        quat = np.repeat(np.stack([setups[i].obstacle_quat for i in boxed]), 2, axis=0)
        lower, _ = planner.checker.bounds(ends, xyz, quat)
        clearance = planner.scene_cfg.clearance
        sure = (lower.reshape(-1, 2) > clearance).all(axis=1)
        for i, s in zip(boxed, sure, strict=True):  # the spheres cannot tell: PyBullet's distances
            if not s:
                scene.load_setup(setups[i])
                ok[i] = all(
                    scene.obstacle_distance(q) > clearance for q in (setups[i].theta0, setups[i].theta_goal)
                )
    return ok


def passing_proposals(
    planner: HybridPlanner, scene: Scene, setups: list[Setup], proposals: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """``(passed (N,) bool, eligible (N,) bool)`` for ``proposals`` (N, K, 7) on ``setups``
    (module docstring). ``passed[i]`` implies ``eligible[i]``; a query that is not eligible has
    not been checked. Loads setups into ``scene`` (PyBullet's undecided rows)."""
    n = len(setups)
    can = eligible(planner, scene, setups, proposals)
    queries = np.flatnonzero(can)
    passed = np.zeros(n, dtype=bool)
    if len(queries) == 0:
        return passed, can
    rows, counts = densify_many(np.stack([polyline(setups[i], proposals[i]) for i in queries]), CHECK_STEP)
    owner = np.repeat(queries, counts)  # (R,) query of each row
    valid = np.all((rows >= THETA_LOWER) & (rows <= THETA_UPPER), axis=1)
    valid &= _box(planner, scene, setups, rows, owner)
    if valid.any():
        valid[valid] = planner.checker.table_validity()(rows[valid])
    if valid.any():
        valid[valid] = ~planner.self_contact.contact(scene, rows[valid])
    bad = np.zeros(n, dtype=bool)
    bad[owner[~valid]] = True
    passed[queries] = ~bad[queries]
    return passed, can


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


def _box(
    planner: HybridPlanner, scene: Scene, setups: list[Setup], rows: np.ndarray, owner: np.ndarray
) -> np.ndarray:
    """(R,) bool: the box tier of each row against its own query's box (True where it has none)."""
    ok = np.ones(len(rows), dtype=bool)
    boxed = np.array([setups[q].has_obstacle for q in owner], dtype=bool)
    if not boxed.any():
        return ok
    idx = np.flatnonzero(boxed)
    xyz = np.stack([setups[q].obstacle_xyz for q in owner[idx]])
    quat = np.stack([setups[q].obstacle_quat for q in owner[idx]])
    lower, upper = planner.checker.bounds(rows[idx], xyz, quat)
    # The sphere tiers in float32, as SphereChecker.tiered_validity compares them.
    margin = np.float32(planner.checker.margin)
    sure_ok = lower.astype(np.float32) > margin
    sure_bad = upper.astype(np.float32) <= margin
    ok[idx] = sure_ok
    undecided = idx[~sure_ok & ~sure_bad]
    for q in np.unique(owner[undecided]):
        scene.load_setup(setups[q])
        for r in undecided[owner[undecided] == q]:
            ok[r] = scene.clear_of_obstacle(rows[r])
    return ok


__all__ = ["densify_many", "eligible", "passing_proposals", "polyline"]
