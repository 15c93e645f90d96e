"""The nine simulator metrics of paper Table 2, computed from executed :class:`Episode` records.

Conventions (pooled over all episodes of one model x mode x setup group):

* ``c%`` episodes with any robot-obstacle collision; ``m_raw%`` episodes ending attached;
  ``m%`` attached and collision-free -- all in percent of episodes. An episode whose planner
  returned no plan (``meta["planned"]`` False, e.g. a hybrid failure status) is not part of ``c%``
  or the execution metrics, and counts as a failure in ``m_raw%`` / ``m%``.
* ``w%`` reached waypoints / all waypoints (IK failures count as not reached), percent.
* ``r`` mean env steps per *executed* waypoint (1 = reached at the first command).
* ``d_goal`` mean final EE-to-goal-cube distance (m).
* ``s_bar`` mean distance between consecutive executed EE waypoints (m), pooled over segments.
* ``alpha_bar`` mean angle (degrees) at each interior executed EE waypoint between the segment
  back to the previous point and the segment on to the next; 180 = straight on, 0 = reversal.
  Angles at a segment shorter than ``MIN_SEGMENT_M`` are undefined and skipped.
* ``d_exec`` mean |predicted EE waypoint - executed EE| over executed waypoints (m).

NaN (rendered "--") where a metric cannot exist: every metric when no waypoint of any episode could
be executed (all IK failed, or no episodes); ``s_bar`` / ``alpha_bar`` when there are no segments /
angles. Pure numpy; no simulator needed.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pandas as pd

from neuroplan.evaluation.execution import Episode
from neuroplan.evaluation.polyline import step_lengths, turning_angles

METRIC_NAMES: tuple[str, ...] = ("c%", "m_raw%", "m%", "w%", "r", "d_goal", "s_bar", "alpha_bar", "d_exec")
MIN_SEGMENT_M = 1e-6  # an executed step shorter than this has no direction


def _as_episodes(episodes: Sequence[Episode] | pd.DataFrame) -> list[Episode]:
    if isinstance(episodes, pd.DataFrame):
        return [Episode.from_row(row) for row in episodes.to_dict(orient="records")]
    return list(episodes)


def episodes_frame(episodes: Sequence[Episode]) -> pd.DataFrame:
    """One row per episode (:meth:`Episode.to_row`), ready for Parquet."""
    return pd.DataFrame([e.to_row() for e in episodes])


def executed_path(ep: Episode) -> np.ndarray:
    """(M, 3) executed EE points of the executed waypoints, in order (M <= T)."""
    return ep.executed_xyz[ep.executed]


def segment_angles_deg(path: np.ndarray, min_segment: float = MIN_SEGMENT_M) -> np.ndarray:
    """(<= M-2,) angles (deg) at interior points of an (M, 3) polyline with both segments of at least
    ``min_segment``; 180 = straight on (:func:`neuroplan.evaluation.polyline.turning_angles`)."""
    angles, valid = turning_angles(path, min_segment)
    return angles[valid]


def _mean(x: np.ndarray) -> float:
    return float(np.mean(x)) if len(x) else float("nan")


def planned(ep: Episode) -> bool:
    """False for an episode whose planner gave no plan (``meta["planned"]``; default True)."""
    value = ep.meta.get("planned", True)
    return True if value is None or (isinstance(value, float) and np.isnan(value)) else bool(value)


def sim_metrics(episodes: Sequence[Episode] | pd.DataFrame) -> dict[str, float]:
    """All nine Table 2 metrics (keys :data:`METRIC_NAMES`) of one group of episodes.

    Episodes without a plan (:func:`planned` False: a planner's failure status) count as failures
    in ``m_raw%`` and ``m%`` (percent of *all* episodes); every other metric is over the planned,
    executed episodes only.
    """
    every = _as_episodes(episodes)
    eps = [e for e in every if planned(e)]
    n_exec = sum(int(e.executed.sum()) for e in eps)
    if not eps or n_exec == 0:
        none_planned = bool(every) and not eps  # every episode a planner failure: m% is 0, not "--"
        return {k: float("nan") for k in METRIC_NAMES} | ({"m_raw%": 0.0, "m%": 0.0} if none_planned else {})
    share = len(eps) / len(every)
    collided = np.array([e.collided for e in eps])
    attached = np.array([e.attached for e in eps])
    reached = np.concatenate([e.reached for e in eps])
    repeats = np.concatenate([e.repeats[e.executed] for e in eps])
    paths = [executed_path(e) for e in eps]
    steps = np.concatenate([step_lengths(p) for p in paths])
    angles = np.concatenate([segment_angles_deg(p) for p in paths])
    dev = np.concatenate(
        [np.linalg.norm(e.predicted_xyz[e.executed] - e.executed_xyz[e.executed], axis=1) for e in eps]
    )
    return {
        "c%": 100.0 * float(collided.mean()),
        "m_raw%": 100.0 * share * float(attached.mean()),
        "m%": 100.0 * share * float((attached & ~collided).mean()),
        "w%": 100.0 * float(reached.mean()),
        "r": _mean(repeats),
        "d_goal": float(np.mean([e.d_goal for e in eps])),
        "s_bar": _mean(steps),
        "alpha_bar": _mean(angles),
        "d_exec": _mean(dev),
    }


def sim_metrics_table(frame: pd.DataFrame, by: Sequence[str]) -> pd.DataFrame:
    """Metrics per group of a per-episode frame (e.g. ``by=["model", "mode", "has_obstacle"]``)."""
    rows = []
    for key, group in frame.groupby(list(by), sort=True):
        key = key if isinstance(key, tuple) else (key,)
        rows.append({**dict(zip(by, key, strict=True)), "episodes": len(group), **sim_metrics(group)})
    return pd.DataFrame(rows)
