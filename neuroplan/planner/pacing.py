"""Execution pacing of a verified path: shorter env steps where the arm passes close to the box.

A verified path keeps ``scene.clearance`` (2 cm) from the box at every densely checked
configuration, but the simulated arm does not follow its env-step targets exactly: position
control moves it ``dq_max`` rad a step with a lag, and at a bend of the path it cuts or overshoots
the corner by up to ~0.07 rad (max-norm), which at the arm's reach is more than 2 cm. On the
default run's four TM+hybrid executions that touched the box (`anywhere` family, 400 obstacle
episodes) the executed robot-box distance fell to -0.6 ... -4.4 mm with steps of ``dq_max``, and
stayed at 21.6 mm or more with every step halved (docs/EXPERIMENTS.md, "Verified plans that
touched the box in execution"). Halving every step doubles the execution time, so only the steps
near the box are split:

1. the path is time-parameterised at ``dq_max`` (:func:`~neuroplan.planning.smoothing.time_parameterise`,
   computed as :func:`~neuroplan.planner.densify.densify_many`: the same rows, bit for bit, without
   its per-segment loop);
2. each waypoint's robot-box distance is bounded from below by the collision spheres (one batched
   call; the bound is conservative, so "near" is decided on the safe side);
3. a step with an end nearer than ``clearance + SLOW_BAND`` is split into ``SLOW_SPLIT`` equal
   steps (the new waypoints lie on the step's segment, so on the verified path).

Far from the box, and without one, the schedule is the plain time parameterisation.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from neuroplan.planner.densify import densify_many

SLOW_BAND = 0.05  # m beyond the clearance: a step that comes nearer the box is split
SLOW_SPLIT = 2  # env steps a near step becomes (its per-step motion at most dq_max / SLOW_SPLIT)

LowerBound = Callable[[np.ndarray], np.ndarray]  # thetas (N, 7) -> (N,) robot-box distance lower bound (m)


def paced_waypoints(path: np.ndarray, dq_max: float, lower: LowerBound | None, near: float) -> np.ndarray:
    """``path`` (K, 7) -> env-step targets (L, 7): steps of at most ``dq_max`` (max-norm), and of at
    most ``dq_max / SLOW_SPLIT`` where an end of the step has ``lower(theta) < near`` (m). Rows 0 and
    L-1 are the path's ends. ``lower`` None (no box): the plain time parameterisation."""
    w = densify_many(np.asarray(path, dtype=np.float64)[None], dq_max)[0]  # (L0, 7) time_parameterise
    if lower is None or len(w) < 2:
        return w
    close = lower(w) < near  # (L0,)
    slow = close[:-1] | close[1:]  # (L0 - 1,) steps with a near end
    if not slow.any():
        return w
    frac = np.arange(1, SLOW_SPLIT)[:, None] / SLOW_SPLIT  # (S-1, 1)
    rows = [w[:1]]
    for j in range(len(w) - 1):
        if slow[j]:
            rows.append(w[j] + (w[j + 1] - w[j]) * frac)  # (S-1, 7) on the step's segment
        rows.append(w[j + 1 : j + 2])
    return np.vstack(rows)


__all__ = ["SLOW_BAND", "SLOW_SPLIT", "paced_waypoints"]
