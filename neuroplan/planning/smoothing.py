"""Path post-processing: dense edge checks, random shortcutting, time parameterisation.

All paths are joint-space polylines ``(K, 7)``; "length" is the sum of Euclidean segment
lengths in radians, and edge checks are spaced by Euclidean distance (as OMPL's motion
validator does), which is never coarser per joint than the same spacing in max-norm.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable

import numpy as np

Validity = Callable[[np.ndarray], bool]
BatchValidity = Callable[[np.ndarray], np.ndarray]  # thetas (N, 7) -> (N,) bool


def path_length(path: np.ndarray) -> float:
    """Joint-space length (rad) of a ``(K, D)`` polyline."""
    path = np.asarray(path, dtype=np.float64)
    return float(np.linalg.norm(np.diff(path, axis=0), axis=1).sum()) if len(path) > 1 else 0.0


def _bisection_order(n: int) -> list[int]:
    """Interior sample indices 1..n-1 of an n-segment edge, coarse-to-fine (midpoint first).

    A collision in the middle of an edge is found after a few checks instead of ~n/2.
    """
    order: list[int] = []
    queue = [(0, n)]
    while queue:
        lo, hi = queue.pop(0)
        if hi - lo < 2:
            continue
        mid = (lo + hi) // 2
        order.append(mid)
        queue.extend(((lo, mid), (mid, hi)))
    return order


def edge_samples(a: np.ndarray, b: np.ndarray, resolution: float) -> np.ndarray:
    """(n + 1, D) the samples :func:`edge_valid` checks on ``a (D,) -> b (D,)``, both ends included."""
    n = max(1, int(np.ceil(np.linalg.norm(b - a) / resolution)))
    samples = a + (b - a) * (np.arange(n + 1, dtype=np.float64)[:, None] / n)
    samples[-1] = b
    return samples


def edge_valid(
    a: np.ndarray,
    b: np.ndarray,
    is_valid: Validity,
    resolution: float,
    is_valid_batch: BatchValidity | None = None,
) -> bool:
    """Whether the straight joint-space edge ``a (7,) -> b (7,)`` is valid at every sample.

    Samples are spaced at most ``resolution`` rad apart (Euclidean); both endpoints are checked.
    With ``is_valid_batch`` all samples go in one call (``is_valid`` is then unused).
    """
    if resolution <= 0:
        raise ValueError("edge_valid: resolution must be > 0")
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    n = max(1, int(np.ceil(np.linalg.norm(b - a) / resolution)))
    delta = b - a
    if is_valid_batch is not None:
        return bool(np.all(is_valid_batch(edge_samples(a, b, resolution))))
    if not is_valid(b) or not is_valid(a):
        return False
    return all(is_valid(a + delta * (i / n)) for i in _bisection_order(n))


def path_valid(
    path: np.ndarray, is_valid: Validity, resolution: float, is_valid_batch: BatchValidity | None = None
) -> bool:
    """Whether every edge of ``path`` (K, 7) passes :func:`edge_valid`."""
    return all(
        edge_valid(path[i], path[i + 1], is_valid, resolution, is_valid_batch) for i in range(len(path) - 1)
    )


def remove_collinear(path: np.ndarray, atol: float = 1e-9) -> np.ndarray:
    """Drop duplicate waypoints and interior waypoints that lie on a straight line.

    ``path`` (K, D) -> (K', D), K' <= K, endpoints kept. Removing a point between two collinear,
    same-direction segments leaves the geometry (and its validity) unchanged.
    """
    path = np.asarray(path, dtype=np.float64)
    if len(path) <= 2:
        return path.copy()
    keep = [path[0]]
    for i in range(1, len(path) - 1):
        prev, cur, nxt = keep[-1], path[i], path[i + 1]
        u, v = cur - prev, nxt - cur
        nu, nv = np.linalg.norm(u), np.linalg.norm(v)
        if nu <= atol:
            continue  # duplicate of the previous kept point
        if nv <= atol:
            continue  # duplicate of the next point; keep that one instead
        if np.dot(u, v) / (nu * nv) >= 1.0 - atol:
            continue  # same direction: cur is on the segment prev -> nxt
        keep.append(cur)
    if np.linalg.norm(path[-1] - keep[-1]) <= atol and len(keep) > 1:
        keep.pop()  # the last kept point duplicates the goal
    keep.append(path[-1])
    return np.stack(keep)


def _point_at(path: np.ndarray, cum: np.ndarray, s: float) -> tuple[int, np.ndarray]:
    """Segment index i and configuration at arc length ``s`` on ``path`` (segment i: path[i] -> path[i+1])."""
    i = int(np.clip(np.searchsorted(cum, s, side="right") - 1, 0, len(path) - 2))
    seg = cum[i + 1] - cum[i]
    frac = 0.0 if seg <= 0 else (s - cum[i]) / seg
    return i, path[i] + (path[i + 1] - path[i]) * min(max(frac, 0.0), 1.0)


def shortcut(
    path: np.ndarray,
    is_valid: Validity,
    edge_resolution: float,
    iterations: int,
    rng: np.random.Generator,
    is_valid_batch: BatchValidity | None = None,
) -> np.ndarray:
    """Random shortcutting of a valid path ``(K, 7)`` -> ``(K', 7)`` with the same endpoints.

    Each iteration draws two arc-length positions on the current path and replaces the stretch
    between them by a straight edge if that edge is valid (checked every ``edge_resolution`` rad).
    The two cut pieces of the old edges are re-checked too, so every edge of the result has passed
    :func:`edge_valid`. By the triangle inequality the length never grows. Collinear leftovers are
    removed at the end. ``is_valid_batch``: check each edge in one call (see :func:`edge_valid`).
    """
    path = np.asarray(path, dtype=np.float64).copy()
    if len(path) < 3:
        return path

    def ok(a: np.ndarray, b: np.ndarray) -> bool:
        return edge_valid(a, b, is_valid, edge_resolution, is_valid_batch)

    def all_ok(edges: list[tuple[np.ndarray, np.ndarray]]) -> bool:
        if is_valid_batch is None:
            return all(ok(a, b) for a, b in edges)  # short-circuits: the shortcut edge first
        # One call for all edges: per-call overhead dominates a batched checker's cost.
        return bool(
            np.all(is_valid_batch(np.vstack([edge_samples(a, b, edge_resolution) for a, b in edges])))
        )

    for _ in range(iterations):
        if len(path) < 3:
            break
        cum = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(path, axis=0), axis=1))])
        total = cum[-1]
        if total <= 0:
            break
        s1, s2 = np.sort(rng.uniform(0.0, total, size=2))
        i1, q1 = _point_at(path, cum, s1)
        i2, q2 = _point_at(path, cum, s2)
        if i2 - i1 < 1:
            continue  # both points on one segment: nothing to gain
        # Candidate: path[:i1+1], q1, q2, path[i2+1:]; skip degenerate cut points at vertices.
        candidate = np.vstack([path[: i1 + 1], q1, q2, path[i2 + 1 :]])
        if path_length(candidate) >= path_length(path) - 1e-12:
            continue
        if not all_ok([(q1, q2), (path[i1], q1), (q2, path[i2 + 1])]):
            continue
        path = remove_collinear(candidate)
    return remove_collinear(path)


def farthest_shortcut(path: np.ndarray, is_valid_batch: BatchValidity, edge_resolution: float) -> np.ndarray:
    """Deterministic shortcut pass over a valid path ``(K, D)`` -> ``(K', D)``, same endpoints.

    From each kept node ``i`` it jumps to a far node ``j`` joined by a valid straight edge: ``j``
    tries the last node, then halves the remaining span towards ``i`` until an edge passes (one
    batched check per try; ``i + 1``, the path's own edge, needs none). So a proposal that hugs a
    good path costs a few calls, not one per random attempt -- with a batched checker the per-call
    overhead, not the state count, dominates. Length never grows (triangle inequality).
    """
    path = np.asarray(path, dtype=np.float64)
    keep, i, last = [0], 0, len(path) - 1
    while i < last:
        j = last
        while j > i + 1 and not np.all(is_valid_batch(edge_samples(path[i], path[j], edge_resolution))):
            j = i + 1 + (j - i - 1) // 2
        keep.append(j)
        i = j
    return path[keep]


def segment_steps(path: np.ndarray, max_step: float) -> np.ndarray:
    """(K-1,) int: how many rows :func:`densify` gives each segment of ``path`` (K, D) (0 = duplicate).

    Row ``sum(steps[:k])`` of the densified path is waypoint k, exactly.
    """
    if max_step <= 0:
        raise ValueError("densify: max_step must be > 0")
    path = np.asarray(path, dtype=np.float64)
    if path.ndim != 2 or len(path) == 0:
        raise ValueError(f"densify: expected a (K, D) path, got shape {path.shape}")
    steps = []
    for a, b in itertools.pairwise(path):
        span = float(np.max(np.abs(b - a))) if len(a) else 0.0
        if span == 0.0:
            steps.append(0)  # duplicate waypoint: no env step needed
            continue
        n = int(np.ceil(span / max_step))
        # Guard against ceil() landing one short through rounding (span / n marginally > max_step).
        if span / n > max_step:
            n += 1
        steps.append(n)
    return np.array(steps, dtype=np.int64)


def densify(path: np.ndarray, max_step: float) -> np.ndarray:
    """Resample ``path`` (K, D) -> (L, D) so consecutive rows differ by at most ``max_step`` per joint.

    Every original waypoint is kept (each segment is split evenly), so start and goal are exact.
    """
    steps = segment_steps(path, max_step)
    path = np.asarray(path, dtype=np.float64)
    out = [path[:1]]
    for (a, b), n in zip(itertools.pairwise(path), steps, strict=True):
        if n == 0:
            continue
        frac = np.arange(1, n + 1, dtype=np.float64)[:, None] / n  # (n, 1)
        seg = a + (b - a) * frac
        seg[-1] = b
        out.append(seg)
    return np.vstack(out)


def time_parameterise(path: np.ndarray, dq_max: float) -> np.ndarray:
    """Env-step schedule of a joint path: ``(K, 7)`` -> ``(L, 7)`` with ``|dtheta|_inf <= dq_max``.

    Row 0 is the start, row L-1 the goal; each following row is one env-step target.
    """
    return densify(path, dq_max)
