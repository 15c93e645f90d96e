"""FM/IM test table (SPEC §7.1, paper Table 1): per-category errors on the FM/IM test set.

FM: mean absolute error (mean over elements and rows) for ``theta``, ``ef_xyz``, ``g_xyz``, ``o_xyz``;
mean geodesic angle (rad) for ``ef_R``, ``g_R``, ``o_R``. IM: MAE of ``dtheta`` and ``dmgt`` against
the commanded action ``a``, fed ``(s, reduce(s_next))``. Raw regression outputs (no rounding of dmgt).
A category with no test rows gets NaN. ``df.attrs["counts"]`` holds the rows per category.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
import torch
from torch import Tensor, nn

from neuroplan.codec import ACTION, STATE, reduce_state
from neuroplan.data.tables import CATEGORY_NAMES, Transitions
from neuroplan.models.losses import geodesic_angle
from neuroplan.names import CATEGORIES, TABLE1_COLUMNS

# Row order as in the paper's Table 1.
# Row order and column names of the paper's Table 1 are defined once, with the reference numbers.
_CODES = {name: code for code, name in CATEGORY_NAMES.items()}
ROWS: tuple[tuple[str, int], ...] = tuple((name, _CODES[name]) for name in CATEGORIES)
FM_MAE_HEADS = ("theta", "ef_xyz", "g_xyz", "o_xyz")
FM_ANGLE_HEADS = ("ef_R", "g_R", "o_R")
COLUMNS: tuple[str, ...] = TABLE1_COLUMNS


@torch.no_grad()
def _batched(fn, arrays: tuple[np.ndarray, ...], device: torch.device, batch_size: int) -> np.ndarray:
    """Apply ``fn`` to float32 row batches of ``arrays``; returns the concatenated float64 output."""
    n = len(arrays[0])
    outs = []
    for i in range(0, n, batch_size):
        batch = [torch.as_tensor(x[i : i + batch_size], dtype=torch.float32, device=device) for x in arrays]
        outs.append(fn(*batch).double().cpu().numpy())
    return np.concatenate(outs) if outs else np.zeros((0,))


def per_row_errors(
    fm: nn.Module,
    im: nn.Module,
    test: Transitions,
    device: torch.device | str | None = None,
    batch_size: int = 8192,
) -> dict[str, np.ndarray]:
    """Per-transition errors, one (N,) array per column of :data:`COLUMNS`."""
    device = torch.device(device or ("cuda" if torch.cuda.is_available() else "cpu"))
    fm, im = fm.to(device).eval(), im.to(device).eval()
    s, a, s_next = (np.asarray(x, np.float64) for x in (test.s, test.a, test.s_next))
    pred = _batched(fm.predict_state, (s, a), device, batch_size)  # (N, 29)
    act = _batched(im, (s, reduce_state(s_next)), device, batch_size)  # (N, 8)
    err: dict[str, np.ndarray] = {}
    for h in FM_MAE_HEADS:
        sl = STATE[h].slice
        err[f"fm_{h}"] = np.abs(pred[:, sl] - s_next[:, sl]).mean(axis=1)
    for h in FM_ANGLE_HEADS:
        sl = STATE[h].slice
        ang: Tensor = geodesic_angle(torch.as_tensor(pred[:, sl]), torch.as_tensor(s_next[:, sl]))
        err[f"fm_{h}"] = ang.numpy()
    for h in ("dtheta", "dmgt"):
        sl = ACTION[h].slice
        err[f"im_{h}"] = np.abs(act[:, sl] - a[:, sl]).mean(axis=1)
    return {c: err[c] for c in COLUMNS}


def evaluate_fm_im(
    fm: nn.Module,
    im: nn.Module,
    test: Transitions,
    device: torch.device | str | None = None,
    batch_size: int = 8192,
) -> pd.DataFrame:
    """The Table 1 frame: index ``no_obstacle``, ``colliding``, ``non_colliding``; columns :data:`COLUMNS`."""
    err = per_row_errors(fm, im, test, device, batch_size)
    cat = np.asarray(test.category)
    table = {}
    counts = {}
    for row, code in ROWS:
        sel = cat == code
        counts[row] = int(sel.sum())
        table[row] = {c: float(err[c][sel].mean()) if sel.any() else float("nan") for c in COLUMNS}
    df = pd.DataFrame.from_dict(table, orient="index")[list(COLUMNS)]
    df.index.name = "category"
    df.attrs["counts"] = counts
    return df
