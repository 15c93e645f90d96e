"""Names shared by several layers, defined once (data, evaluation, reporting and the pipeline use them).

- ``SETUPS``: the two kinds of scene (no obstacle / one box); the geometric metrics add ``ALL_SETUPS``;
  ``UNSCREENED`` names the obstacle setups of the unscreened evaluation set (Table 2's extra block).
- ``CATEGORIES``: FM/IM test transitions (paper Table 1 rows, in its order).
- ``MODES``: how a planned trajectory is executed (joint configurations / EE points through IK).
- ``TABLE1_COLUMNS`` / ``TABLE2_METRICS``: the paper's table columns; ``SIM_METRIC_KEYS`` maps the
  simulator metric names of :mod:`neuroplan.evaluation.sim_metrics` to Table 2's short names.
- ``CHECKPOINT``: the model file inside every model folder.
"""

from __future__ import annotations

SETUPS: tuple[str, ...] = ("no_obstacle", "obstacle")
UNSCREENED = "obstacle_unscreened"  # the unscreened evaluation set's setup name (no paper value)
ALL_SETUPS = "all"
CATEGORIES: tuple[str, ...] = ("no_obstacle", "colliding", "non_colliding")
MODES: tuple[str, ...] = ("cfg", "ee_ik")
TABLE1_COLUMNS: tuple[str, ...] = (
    "fm_theta",
    "fm_ef_xyz",
    "fm_ef_R",
    "fm_g_xyz",
    "fm_g_R",
    "fm_o_xyz",
    "fm_o_R",
    "im_dtheta",
    "im_dmgt",
)
SIM_METRIC_KEYS: dict[str, str] = {
    "c%": "c",
    "m_raw%": "m_raw",
    "m%": "m",
    "w%": "w",
    "r": "r",
    "d_goal": "d_goal",
    "s_bar": "s",
    "alpha_bar": "alpha",
    "d_exec": "d_exec",
}
TABLE2_METRICS: tuple[str, ...] = tuple(SIM_METRIC_KEYS.values())
CHECKPOINT = "model.pt"
