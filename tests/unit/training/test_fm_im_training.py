"""FM/IM training on a tiny kinematic toy (not a simulator mock): loss goes down, errors are one line."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
import torch

from neuroplan.codec import OBSTACLE_SLICE, STATE, STATE_DIM, canonical_quat
from neuroplan.config import FMConfig, IMConfig, TrainConfig, to_dict
from neuroplan.data.tables import COLLIDING, NO_OBSTACLE, NON_COLLIDING, Transitions
from neuroplan.errors import TrainingError
from neuroplan.models import load_checkpoint, read_checkpoint
from neuroplan.training import split_by_setup, train_fm, train_im

FAST = TrainConfig(lr=3e-3, batch_size=64, epochs=6, patience=0, seed=0)


def _euler_quat(roll: np.ndarray, pitch: np.ndarray, yaw: np.ndarray) -> np.ndarray:
    """(N, 4) xyzw, canonical sign, of the rotation Rz(yaw) Ry(pitch) Rx(roll)."""
    cr, sr, cp, sp, cy, sy = (f(x / 2) for x in (roll, pitch, yaw) for f in (np.cos, np.sin))
    q = np.stack(
        [
            sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy,
            cr * cp * cy + sr * sp * sy,
        ],
        1,
    )
    return canonical_quat(q)


def _toy_state(theta: np.ndarray, mgt: np.ndarray, goal: np.ndarray, obs: np.ndarray | None) -> np.ndarray:
    """(N, 29): a fake planar 'FK' so that ef_xyz/ef_R are smooth functions of theta."""
    n = len(theta)
    s = np.zeros((n, STATE_DIM))
    s[:, STATE["theta"].slice] = theta
    s[:, STATE["mgt"].slice] = mgt[:, None]
    c = np.cumsum(theta[:, :3], axis=1)
    s[:, STATE["ef_xyz"].slice] = np.stack(
        [0.4 * np.cos(c).sum(1) / 3, 0.4 * np.sin(c).sum(1) / 3, 0.3 + 0.1 * np.sin(theta[:, 3])], 1
    )
    yaw = theta[:, 0] + theta[:, 6]
    s[:, STATE["ef_R"].slice] = _euler_quat(theta[:, 4], theta[:, 5], yaw)
    s[:, STATE["g_xyz"].slice] = goal[:, :3]
    s[:, STATE["g_R"].slice] = canonical_quat(
        np.stack([0 * yaw, 0 * yaw, np.sin(goal[:, 3]), np.cos(goal[:, 3])], 1)
    )
    if obs is None:
        s[:, OBSTACLE_SLICE] = -2.0
    else:
        s[:, STATE["o_xyz"].slice] = obs[:, :3]
        s[:, STATE["o_R"].slice] = canonical_quat(
            np.stack([0 * yaw, 0 * yaw, np.sin(obs[:, 3]), np.cos(obs[:, 3])], 1)
        )
    return s


def toy_transitions(n_setups: int, steps: int, seed: int, p_switch: float = 0.2) -> Transitions:
    """Setups with ``steps`` consecutive transitions; theta_next = theta + a, or 0.2 a when 'colliding';
    the magnet is switched (dmgt = +-1) with probability ``p_switch``."""
    rng = np.random.default_rng(np.random.SeedSequence(seed))
    rows: dict[str, list] = {k: [] for k in ("setup_id", "category", "s", "a", "a_real", "s_next")}
    for sid in range(n_setups):
        cat = (NO_OBSTACLE, NON_COLLIDING, COLLIDING)[sid % 3]
        goal = np.concatenate([rng.uniform(-0.5, 0.5, 3), rng.uniform(-1, 1, 1)])[None]
        obs = (
            None
            if cat == NO_OBSTACLE
            else np.concatenate([rng.uniform(-0.5, 0.5, 3), rng.uniform(-1, 1, 1)])[None]
        )
        theta, mgt = rng.uniform(-1, 1, (1, 7)), np.zeros(1)
        for _ in range(steps):
            a = np.concatenate(
                [
                    rng.uniform(-0.06, 0.06, (1, 7)),
                    rng.choice([-1.0, 0.0, 1.0], (1, 1), p=[p_switch / 2, 1 - p_switch, p_switch / 2]),
                ],
                1,
            )
            real = a[:, :7] * (0.2 if cat == COLLIDING else 1.0)
            mgt_next = np.clip(mgt + a[:, 7], 0, 1)
            s, s_next = _toy_state(theta, mgt, goal, obs), _toy_state(theta + real, mgt_next, goal, obs)
            for k, v in zip(rows, ([sid], [cat], s, a, real, s_next), strict=True):
                rows[k].append(np.asarray(v))
            theta, mgt = theta + real, mgt_next
    cat_arr = np.concatenate(rows["category"]).astype(np.int8)
    return Transitions(
        np.concatenate(rows["setup_id"]).astype(np.int64),
        cat_arr,
        *(np.concatenate(rows[k]) for k in ("s", "a", "a_real", "s_next")),
    )


@pytest.fixture(scope="module")
def d1() -> Transitions:
    return toy_transitions(n_setups=90, steps=6, seed=1)


def test_split_is_by_setup_and_seeded(d1: Transitions) -> None:
    tr, va = split_by_setup(d1.setup_id, 0.2, seed=5)
    assert not set(d1.setup_id[tr]) & set(d1.setup_id[va])
    assert len(tr) + len(va) == len(d1) and len(set(d1.setup_id[va])) == 18
    _, va2 = split_by_setup(d1.setup_id, 0.2, seed=5)
    assert np.array_equal(va, va2)


def test_train_fm_lowers_val_loss_and_writes_best(d1: Transitions, tmp_path: Path) -> None:
    cfg = FMConfig(trunk=[64], head_hidden=32, collision_weight=0.0, train=FAST)
    logged: list[tuple[dict, int]] = []
    summary = train_fm(d1, cfg, tmp_path, on_metrics=lambda m, step: logged.append((m, step)), progress=False)
    val0 = logged[0][0]["val/loss"]
    assert summary["best_val_loss"] < 0.7 * val0
    assert summary["epochs_run"] == 6 and {"val/theta", "train/theta", "val/ef_R"} <= set(summary)
    assert [step for _, step in logged] == list(range(7))
    assert {"train/loss", "val/mgt", "lr", "grad_norm"} <= set(logged[-1][0])
    ck = read_checkpoint(tmp_path / "model.pt")
    assert ck["extra"]["epoch"] == summary["best_epoch"]
    fm = load_checkpoint(tmp_path / "model.pt", "fm", expected_cfg=to_dict(cfg))
    assert fm.in_norm.std.shape == (37,)


def test_fm_collision_head_learns_the_collided_label(d1: Transitions, tmp_path: Path) -> None:
    cfg = FMConfig(trunk=[64], head_hidden=32, collision_weight=1.0, train=FAST)
    logged: list[tuple[dict, int]] = []
    train_fm(d1, cfg, tmp_path, on_metrics=lambda m, step: logged.append((m, step)), progress=False)
    bce0, bce = logged[0][0]["val/collision"], min(m["val/collision"] for m, _ in logged)
    assert bce0 == pytest.approx(np.log(2), abs=0.15) and bce < 0.9 * bce0, (bce0, bce)
    fm = load_checkpoint(tmp_path / "model.pt", "fm")
    with torch.no_grad():
        p = torch.sigmoid(fm.collision_logit(torch.as_tensor(d1.s).float(), torch.as_tensor(d1.a).float()))
    # In the toy data only "no obstacle" is predictable from (s, a): those rows never collide.
    free = d1.category == NO_OBSTACLE
    assert float(p[d1.collided].mean()) > float(p[free].mean()) + 0.2


def test_train_fm_is_deterministic(d1: Transitions, tmp_path: Path) -> None:
    cfg = FMConfig(trunk=[32], head_hidden=16, train=dataclasses.replace(FAST, epochs=2))
    a = train_fm(d1, cfg, tmp_path / "a", progress=False, device="cpu")
    b = train_fm(d1, cfg, tmp_path / "b", progress=False, device="cpu")
    assert a["best_val_loss"] == b["best_val_loss"]
    wa = load_checkpoint(tmp_path / "a" / "model.pt", "fm").state_dict()
    wb = load_checkpoint(tmp_path / "b" / "model.pt", "fm").state_dict()
    assert all(torch.equal(wa[k], wb[k]) for k in wa)


def test_train_im_lowers_val_loss(tmp_path: Path) -> None:
    # The toy's magnet command leaves no trace in the reduced next state (it cannot be inferred), so
    # the IM toy never switches it; dtheta is read from the EE motion.
    d2 = toy_transitions(n_setups=1500, steps=1, seed=2, p_switch=0.0)
    cfg = IMConfig(hidden=[64, 64], train=FAST)
    logged: list[dict] = []
    summary = train_im(d2, cfg, tmp_path, on_metrics=lambda m, _step: logged.append(m), progress=False)
    assert summary["best_val_loss"] < 0.8 * logged[0]["val/loss"]
    assert summary["val/dtheta"] < 0.8 * logged[0]["val/dtheta"]
    assert {"val/dtheta", "val/dmgt"} <= set(summary)
    load_checkpoint(tmp_path / "model.pt", "im", expected_cfg=to_dict(cfg))


def test_nan_in_data_is_one_line_training_error(d1: Transitions, tmp_path: Path) -> None:
    s_next = d1.s_next.copy()
    s_next[7, 3] = np.nan
    bad = dataclasses.replace(d1, s_next=s_next)
    with pytest.raises(TrainingError) as exc:
        train_fm(bad, FMConfig(trunk=[8], head_hidden=4, train=FAST), tmp_path, progress=False)
    msg = str(exc.value)
    assert "\n" not in msg and "'s_next'" in msg and "row 7" in msg
    assert not (tmp_path / "model.pt").exists()


def test_non_finite_loss_stops_and_keeps_checkpoint(d1: Transitions, tmp_path: Path) -> None:
    # A huge lr is not guaranteed to diverge, so force it: with a loss weight of 1e30 the untrained
    # loss is finite but the squared gradient norm overflows float32 on the first step.
    cfg = FMConfig(trunk=[8], head_hidden=4, head_weights={"theta": 1e30}, train=FAST)
    with pytest.raises(TrainingError) as exc:
        train_fm(d1, cfg, tmp_path, progress=False)
    assert "\n" not in str(exc.value) and "non-finite" in str(exc.value)
    assert read_checkpoint(tmp_path / "model.pt")["extra"]["epoch"] == 0
