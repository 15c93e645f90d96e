"""The FM/IM table has the paper's Table 1 rows and columns and correct per-category numbers."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from torch import Tensor, nn

from neuroplan.codec import OBSTACLE_SLICE, STATE, STATE_DIM, STATE_HEADS
from neuroplan.data.tables import COLLIDING, NO_OBSTACLE, NON_COLLIDING, Transitions
from neuroplan.evaluation.fm_im import COLUMNS, evaluate_fm_im

PAPER_ROWS = ["no_obstacle", "colliding", "non_colliding"]
PAPER_COLUMNS = [
    "fm_theta",
    "fm_ef_xyz",
    "fm_ef_R",
    "fm_g_xyz",
    "fm_g_R",
    "fm_o_xyz",
    "fm_o_R",
    "im_dtheta",
    "im_dmgt",
]


class ShiftFM(nn.Module):
    """Predicts s_next = s, except theta + 0.1 and ef_R rotated 90 deg about z."""

    def predict_state(self, s: Tensor, a: Tensor) -> Tensor:  # noqa: ARG002 (the FM's interface)  (B, 29), (B, 8) -> (B, 29)
        out = s.clone()
        out[:, STATE["theta"].slice] += 0.1
        out[:, STATE["ef_R"].slice] = torch.tensor([0.0, 0.0, math.sin(math.pi / 4), math.cos(math.pi / 4)])
        return out


class ConstIM(nn.Module):
    def forward(self, s: Tensor, s_red: Tensor) -> Tensor:  # noqa: ARG002 (the IM's interface)  (B, 29), (B, 21) -> (B, 8)
        return torch.full((len(s), 8), 0.5)


def _test_set(n_per: int) -> Transitions:
    rng = np.random.default_rng(0)
    n = 3 * n_per
    s = rng.normal(size=(n, STATE_DIM))
    for h in STATE_HEADS:
        if h.is_quaternion:
            s[:, h.slice] = [0.0, 0.0, 0.0, 1.0]
    cat = np.repeat(np.array([NO_OBSTACLE, NON_COLLIDING, COLLIDING], np.int8), n_per)
    s[cat == NO_OBSTACLE, OBSTACLE_SLICE] = -2.0
    a = np.zeros((n, 8))
    a[cat == COLLIDING, :7] = 1.5  # |0.5 - 1.5| = 1 on colliding rows only
    return Transitions(np.arange(n), cat, s, a, a[:, :7].copy(), s.copy())


def test_table_rows_columns_and_values() -> None:
    df = evaluate_fm_im(ShiftFM(), ConstIM(), _test_set(7), device="cpu", batch_size=5)
    assert list(df.index) == PAPER_ROWS and list(df.columns) == PAPER_COLUMNS == list(COLUMNS)
    assert df.attrs["counts"] == {"no_obstacle": 7, "colliding": 7, "non_colliding": 7}
    np.testing.assert_allclose(df["fm_theta"], 0.1, atol=1e-6)
    np.testing.assert_allclose(df["fm_ef_R"], math.pi / 2, atol=1e-5)
    np.testing.assert_allclose(df[["fm_ef_xyz", "fm_g_xyz", "fm_g_R", "fm_o_xyz", "fm_o_R"]], 0.0, atol=1e-5)
    assert df.loc["colliding", "im_dtheta"] == pytest.approx(1.0)
    assert df.loc["no_obstacle", "im_dtheta"] == pytest.approx(0.5)
    assert df.loc["non_colliding", "im_dmgt"] == pytest.approx(0.5)


def test_real_models_and_missing_category() -> None:
    from neuroplan.config import FMConfig, IMConfig
    from neuroplan.models import ForwardModel, InverseModel

    test = _test_set(4)
    only = test.subset(np.flatnonzero(test.category != COLLIDING))
    df = evaluate_fm_im(
        ForwardModel(FMConfig(trunk=[8], head_hidden=4)), InverseModel(IMConfig(hidden=[8])), only
    )
    assert df.loc["colliding"].isna().all()
    assert df.loc[["no_obstacle", "non_colliding"]].notna().all().all()
