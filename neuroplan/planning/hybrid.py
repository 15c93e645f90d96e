"""Verified hybrid planner (SPEC §11): a proposal checked densely, repaired where it collides.

A proposal (e.g. a trajectory model's theta waypoints) becomes a plan in these steps:

1. **check** -- start, goal and the proposal's polyline densified to ``CHECK_STEP`` rad per joint per
   step go through the batched checker in one call. An invalid start or goal ends the query.
2. **repair** -- each colliding stretch is cut out between the nearest collision-free *waypoints*
   around it (they exist: start and goal are valid) and re-planned there with RRT-Connect; a stretch
   may use ``REPAIR_SHARE`` of the remaining time budget.
3. **rrt** -- if a repair fails, RRT-Connect from start to goal with the rest of the budget.
4. **smooth** -- a farthest-first shortcut pass (:func:`~neuroplan.planning.smoothing.farthest_shortcut`),
   then ``SHORTCUT_ROUNDS`` rounds of ``RANDOM_SHORTCUTS`` random shortcut candidates, each round's
   edges checked in one batched call (:func:`batched_shortcuts`).
5. **verify** -- the final polyline is densified to ``CHECK_STEP`` again and checked; a plan that
   fails goes back to step 2 (up to ``MAX_ROUNDS``). A shortcut that fails is dropped for the
   polyline it came from, which had passed.

Every returned plan passed the dense check; a query that cannot be solved in the budget gets a
status and no path. Only numpy and the planning modules: the checker is a callable
``is_valid_batch(thetas (N, 7)) -> (N,) bool`` (e.g. ``SphereChecker.validity``) and the
proposal is an array, so this module knows neither the simulator nor the models.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from neuroplan.config import PlannerConfig
from neuroplan.planning.rrt import BatchValidity, plan_rrt_connect
from neuroplan.planning.smoothing import (
    _point_at,
    densify,
    edge_samples,
    farthest_shortcut,
    remove_collinear,
    segment_steps,
)

HybridStatus = Literal[
    "ok_proposal", "ok_repaired", "ok_rrt", "invalid_start", "invalid_goal", "timeout", "failed"
]
SolvedBy = Literal["proposal", "repair", "rrt"]
CHECK_STEP = 0.01  # rad per joint between consecutive checked states (SPEC §11)
REPAIR_SHARE = 0.5  # at most this share of the remaining budget per repaired stretch
MAX_ROUNDS = 3  # check -> repair rounds before the query counts as failed
STEPS = ("check", "repair", "rrt", "smooth", "verify")
# Smoothing: the farthest-first pass, then random shortcut candidates, this many a round. On 25 obstacle
# setups with 51-waypoint proposals, farthest-first + 20 left paths as short as 60 random shortcuts
# alone (median 1.026 vs 1.024 x the straight line) at 0.27x the smoothing time (docs/DECISIONS.md).
RANDOM_SHORTCUTS = 20
SHORTCUT_ROUNDS = 2  # rounds of RANDOM_SHORTCUTS candidates, one checker call each (docs/DECISIONS.md)


@dataclass(frozen=True)
class HybridResult:
    """Outcome of one hybrid query; ``path`` and ``dense`` are None unless the status starts "ok"."""

    path: np.ndarray | None  # (K, 7) waypoints from start to goal, inside the joint limits
    dense: np.ndarray | None  # (L, 7) the same polyline at <= CHECK_STEP per joint; every row passed
    status: HybridStatus
    solved_by: SolvedBy | None  # which step produced the collision-free path
    times: dict[str, float] = field(default_factory=dict)  # seconds per step (STEPS) and "total"
    repaired: int = 0  # colliding stretches repaired

    @property
    def ok(self) -> bool:
        return self.status.startswith("ok")


class _Clock:
    """Per-step stopwatch against one budget."""

    def __init__(self, budget: float) -> None:
        self.t0 = time.perf_counter()
        self.budget = budget
        self.times = dict.fromkeys(STEPS, 0.0)

    def left(self) -> float:
        return self.budget - (time.perf_counter() - self.t0)

    def add(self, step: str, since: float) -> None:
        self.times[step] += time.perf_counter() - since

    def done(self) -> dict[str, float]:
        return {**self.times, "total": time.perf_counter() - self.t0}


def _single(is_valid_batch: BatchValidity) -> Callable[[np.ndarray], bool]:
    """``is_valid(theta (7,)) -> bool`` from the batched checker (OMPL's single-state queries)."""
    return lambda theta: bool(is_valid_batch(np.asarray(theta, dtype=np.float64)[None])[0])


def _next_seed(seeds: np.random.SeedSequence) -> int:
    """A fresh RRT-Connect seed from the query's seed sequence (deterministic order)."""
    return int(seeds.spawn(1)[0].generate_state(1)[0])


def check_polyline(nodes: np.ndarray, is_valid_batch: BatchValidity) -> tuple[np.ndarray, np.ndarray]:
    """Dense check of ``nodes`` (K, 7): (valid (L,) bool per dense row, row of each node (K,) int)."""
    node_row = np.concatenate([[0], np.cumsum(segment_steps(nodes, CHECK_STEP))])
    return np.asarray(is_valid_batch(densify(nodes, CHECK_STEP)), dtype=bool), node_row


def colliding_stretches(valid: np.ndarray, node_row: np.ndarray) -> list[tuple[int, int]]:
    """Node index pairs (i, j), i < j, in path order: each invalid dense row lies between the last
    valid node i before it and the first valid node j after it.

    ``valid`` (L,) per dense row, ``node_row`` (K,) increasing row of each node; node 0 and node
    K-1 must be valid. Rows between the same two valid nodes share one stretch, so stretches never
    overlap (a later row's valid node before it is never earlier than an earlier row's).
    """
    ok_nodes = np.flatnonzero(valid[node_row])
    ok_rows = node_row[ok_nodes]
    bad = np.flatnonzero(~valid)
    before = ok_nodes[np.searchsorted(ok_rows, bad) - 1]
    after = ok_nodes[np.searchsorted(ok_rows, bad, side="right")]
    return list(dict.fromkeys(zip(before.tolist(), after.tolist(), strict=True)))


def _rrt(
    a: np.ndarray,
    b: np.ndarray,
    is_valid_batch: BatchValidity,
    cfg: PlannerConfig,
    timeout: float,
    seed: int,
    bounds: tuple[np.ndarray, np.ndarray],
) -> np.ndarray | None:
    """(M, 7) RRT-Connect path a -> b within ``timeout`` s, edges checked in batches; None if none."""
    if timeout <= 0:
        return None
    res = plan_rrt_connect(
        a,
        b,
        _single(is_valid_batch),
        dataclasses.replace(cfg, timeout=timeout),
        seed,
        *bounds,
        is_valid_batch=is_valid_batch,
    )
    return res.path if res.ok else None


def _repair(
    nodes: np.ndarray,
    stretches: list[tuple[int, int]],
    is_valid_batch: BatchValidity,
    cfg: PlannerConfig,
    clock: _Clock,
    seeds: np.random.SeedSequence,
    bounds: tuple[np.ndarray, np.ndarray],
) -> np.ndarray | None:
    """``nodes`` (K, 7) with each stretch (i, j) replaced by an RRT-Connect path; None if one fails."""
    pieces, last = [], 0
    for i, j in stretches:
        sub = _rrt(
            nodes[i], nodes[j], is_valid_batch, cfg, clock.left() * REPAIR_SHARE, _next_seed(seeds), bounds
        )
        if sub is None:
            return None
        pieces += [nodes[last:i], sub[:-1]]
        last = j
    pieces.append(nodes[last:])
    return np.vstack(pieces)


def _ends(
    start: np.ndarray, goal: np.ndarray, is_valid_batch: BatchValidity, lower: np.ndarray, upper: np.ndarray
) -> HybridStatus | None:
    """ "invalid_start" / "invalid_goal" when an end is outside the limits or collides, else None."""
    ends = np.stack([start, goal])
    inside = np.all((ends >= lower) & (ends <= upper), axis=1)
    ok = inside & np.asarray(is_valid_batch(ends), dtype=bool)
    if not ok[0]:
        return "invalid_start"
    return None if ok[1] else "invalid_goal"


def plan_hybrid(
    start: np.ndarray,
    goal: np.ndarray,
    proposal: np.ndarray,
    is_valid_batch: BatchValidity,
    cfg: PlannerConfig,
    seed: int,
    lower: np.ndarray,
    upper: np.ndarray,
    budget: float | None = None,
) -> HybridResult:
    """Plan ``start`` (7,) -> ``goal`` (7,) from ``proposal`` (K, 7) waypoints (K >= 0; they are
    clipped to ``lower``/``upper`` (7,)); see the module docstring for the steps.

    ``budget`` (s, default ``cfg.timeout``) bounds the whole query. Deterministic in ``seed`` apart
    from where the budget cuts RRT-Connect short.
    """
    clock = _Clock(cfg.timeout if budget is None else budget)
    start, goal = (np.asarray(x, dtype=np.float64) for x in (start, goal))
    lower, upper = (np.asarray(x, dtype=np.float64) for x in (lower, upper))
    proposal = np.asarray(proposal, dtype=np.float64).reshape(-1, len(start))
    if start.shape != goal.shape or not np.all(np.isfinite(np.vstack([start, goal, proposal]))):
        raise ValueError("plan_hybrid: start, goal (D,) and proposal (K, D) must be finite")
    proposal = np.clip(proposal, lower, upper)
    t = time.perf_counter()
    bad_end = _ends(start, goal, is_valid_batch, lower, upper)
    if bad_end is not None:
        clock.add("check", t)
        return HybridResult(None, None, bad_end, None, clock.done())
    nodes = np.vstack([start, proposal, goal])
    seeds = np.random.SeedSequence(seed)
    return _solve(nodes, is_valid_batch, cfg, clock, seeds, (lower, upper), t)


def _solve(
    nodes: np.ndarray,
    is_valid_batch: BatchValidity,
    cfg: PlannerConfig,
    clock: _Clock,
    seeds: np.random.SeedSequence,
    bounds: tuple[np.ndarray, np.ndarray],
    t: float,
) -> HybridResult:
    """Rounds of dense check -> repair (or full RRT-Connect) until a polyline passes; then smooth."""
    solved_by: SolvedBy = "proposal"
    repaired = 0
    for rnd in range(MAX_ROUNDS + 1):
        valid, node_row = check_polyline(nodes, is_valid_batch)
        clock.add("check" if rnd == 0 else "verify", t)
        if valid.all():
            return _finish(nodes, solved_by, repaired, is_valid_batch, cfg, clock, seeds)
        if rnd == MAX_ROUNDS:
            break
        stretches = colliding_stretches(valid, node_row)
        t = time.perf_counter()
        fixed = _repair(nodes, stretches, is_valid_batch, cfg, clock, seeds, bounds)
        clock.add("repair", t)
        if fixed is not None:
            solved_by = "repair" if solved_by == "proposal" else solved_by
            repaired += len(stretches)
        else:
            t = time.perf_counter()
            fixed = _rrt(nodes[0], nodes[-1], is_valid_batch, cfg, clock.left(), _next_seed(seeds), bounds)
            clock.add("rrt", t)
            if fixed is None:
                return HybridResult(None, None, "timeout", None, clock.done(), repaired)
            solved_by = "rrt"
        nodes = fixed
        t = time.perf_counter()
    return HybridResult(None, None, "failed", None, clock.done(), repaired)


def batched_shortcuts(
    path: np.ndarray, is_valid_batch: BatchValidity, resolution: float, n: int, rng: np.random.Generator
) -> np.ndarray:
    """One round of random shortcutting of a valid path (K, D) -> (K', D), same endpoints, with one
    checker call: ``n`` candidate pairs of arc-length positions are drawn, every candidate's new edge
    goes through ``is_valid_batch`` together (samples every ``resolution`` rad, as
    :func:`~neuroplan.planning.smoothing.edge_valid`; the cut pieces lie on edges that passed, and
    :func:`plan_hybrid` checks its result densely before it is returned), and the valid ones are
    applied largest gain first, skipping any that shares a segment with one already taken (so the
    kept ones are independent). Length never grows; collinear leftovers are removed. Sequential
    shortcutting (:func:`~neuroplan.planning.smoothing.shortcut`) pays one call per candidate."""
    path = np.asarray(path, dtype=np.float64)
    if len(path) < 3 or n <= 0:
        return path
    cum = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(path, axis=0), axis=1))])
    if cum[-1] <= 0:
        return path
    cands = []
    for s1, s2 in np.sort(rng.uniform(0.0, cum[-1], (n, 2)), axis=1):
        (i1, q1), (i2, q2) = _point_at(path, cum, s1), _point_at(path, cum, s2)
        gain = (s2 - s1) - float(np.linalg.norm(q2 - q1))
        if i2 - i1 >= 1 and gain > 1e-12:
            cands.append((gain, i1, i2, q1, q2))
    if not cands:
        return path
    # The new edges only: a cut piece lies on an edge of the path that passed (and the caller checks
    # the result densely before it is used).
    edges = [edge_samples(q1, q2, resolution) for _, _, _, q1, q2 in cands]
    counts = [len(e) for e in edges]
    ok = np.asarray(is_valid_batch(np.vstack(edges)), dtype=bool)
    valid = np.logical_and.reduceat(ok, np.concatenate([[0], np.cumsum(counts)[:-1]]))
    taken: list[tuple[int, int, np.ndarray, np.ndarray]] = []
    for k in sorted(np.flatnonzero(valid), key=lambda k: -cands[k][0]):
        _, i1, i2, q1, q2 = cands[k]
        if all(i2 < a or i1 > b for a, b, _, _ in taken):
            taken.append((i1, i2, q1, q2))
    pieces, last = [], 0
    for i1, i2, q1, q2 in sorted(taken, key=lambda t: t[0]):
        pieces += [path[last : i1 + 1], q1[None], q2[None]]
        last = i2 + 1
    pieces.append(path[last:])
    return remove_collinear(np.vstack(pieces))


def _finish(
    nodes: np.ndarray,
    solved_by: SolvedBy,
    repaired: int,
    is_valid_batch: BatchValidity,
    cfg: PlannerConfig,
    clock: _Clock,
    seeds: np.random.SeedSequence,
) -> HybridResult:
    """Shortcut ``nodes`` (K, 7), which passed the dense check; keep the result only if it passes too."""
    t = time.perf_counter()
    rng = np.random.default_rng(seeds.spawn(1)[0])
    short = farthest_shortcut(remove_collinear(nodes), is_valid_batch, cfg.edge_resolution)
    for _ in range(SHORTCUT_ROUNDS):
        short = batched_shortcuts(
            short, is_valid_batch, cfg.edge_resolution, min(cfg.shortcut_iterations, RANDOM_SHORTCUTS), rng
        )
    clock.add("smooth", t)
    t = time.perf_counter()
    dense = densify(short, CHECK_STEP)
    if not np.all(is_valid_batch(dense)):
        short, dense = nodes, densify(nodes, CHECK_STEP)  # exactly the polyline that passed
    clock.add("verify", t)
    status: HybridStatus = {"proposal": "ok_proposal", "repair": "ok_repaired", "rrt": "ok_rrt"}[solved_by]
    return HybridResult(short, dense, status, solved_by, clock.done(), repaired)
