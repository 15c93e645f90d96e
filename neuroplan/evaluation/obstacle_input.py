"""Does a TM use its obstacle input? The same episodes planned with counterfactual boxes.

A TM sees the box only through the obstacle slice ``o = (o_xyz, o_R)`` of its query ``(s_0, s_T)``.
For obstacle episodes ``i`` of the test set, with the simulator always holding the *true* box:

- ``true``: the query as it is, ``o_i`` (Table 2's plans);
- ``swapped``: another episode's box, ``o_{π(i)}`` with ``π`` the cyclic shift of the episodes
  (every episode gets a different one; boxes sit near each query's own start-goal midpoint, so
  another's is usually elsewhere);
- ``none``: the no-obstacle sentinel (:data:`~neuroplan.codec.NO_OBSTACLE_VALUE`).

A planner that avoids *this* box collides more with ``swapped`` than with ``true``; a planner whose
detour ignores where the box is collides as little with ``swapped`` as with ``true``, and only
``none`` shows that it reacts to a box at all.
"""

from __future__ import annotations

import numpy as np

from neuroplan.codec import NO_OBSTACLE_VALUE, OBSTACLE_SLICE
from neuroplan.errors import NeuroplanError

CONDITIONS: tuple[str, ...] = ("true", "swapped", "none")


def counterfactual_queries(
    s0: np.ndarray, sT: np.ndarray, rows: np.ndarray, condition: str
) -> tuple[np.ndarray, np.ndarray]:
    """Copies of the queries ``s0``, ``sT`` (N, 29) whose ``rows`` (R,) carry the ``condition``'s box.

    Only the obstacle slice of those rows changes; ``swapped`` gives row ``rows[k]`` the box of
    ``rows[k - 1]`` (in start and goal state alike, as a real query has one box).
    """
    if condition not in CONDITIONS:
        raise ValueError(f"unknown obstacle-input condition {condition!r}; expected one of {CONDITIONS}")
    rows = np.asarray(rows, dtype=np.int64)
    if condition == "swapped" and len(rows) < 2:
        raise NeuroplanError("swapping boxes needs at least two obstacle episodes (eval.episodes >= 2)")
    q0, qT = np.array(s0, dtype=np.float64), np.array(sT, dtype=np.float64)
    if condition == "swapped":
        donors = np.roll(rows, 1)
        q0[rows, OBSTACLE_SLICE] = s0[donors, OBSTACLE_SLICE]
        qT[rows, OBSTACLE_SLICE] = sT[donors, OBSTACLE_SLICE]
    elif condition == "none":
        q0[rows, OBSTACLE_SLICE] = NO_OBSTACLE_VALUE
        qT[rows, OBSTACLE_SLICE] = NO_OBSTACLE_VALUE
    return q0, qT
