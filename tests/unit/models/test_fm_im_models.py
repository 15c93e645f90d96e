"""ForwardModel / InverseModel shapes, output constraints and normalisation."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from neuroplan.codec import (
    ACTION_DIM,
    OBSTACLE_SLICE,
    REDUCED_DIM,
    STATE,
    STATE_DIM,
    STATE_HEADS,
    reduce_state,
)
from neuroplan.config import FMConfig, IMConfig
from neuroplan.models import ForwardModel, InverseModel

SMALL_FM = FMConfig(trunk=[32], head_hidden=16)
SMALL_IM = IMConfig(hidden=[32, 32])


def random_batch(n: int, seed: int = 0, obstacle: bool = True) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(s, a, s_next) with unit quaternions; ``obstacle=False`` puts the sentinel in."""
    rng = np.random.default_rng(seed)
    s = rng.normal(size=(n, STATE_DIM))
    for h in STATE_HEADS:
        if h.is_quaternion:
            s[:, h.slice] /= np.linalg.norm(s[:, h.slice], axis=1, keepdims=True)
    s[:, STATE["mgt"].slice] = rng.integers(0, 2, size=(n, 1))
    if not obstacle:
        s[:, OBSTACLE_SLICE] = -2.0
    a = np.concatenate([rng.uniform(-0.06, 0.06, (n, 7)), rng.integers(-1, 2, (n, 1))], axis=1)
    s_next = s.copy()
    s_next[:, STATE["theta"].slice] += a[:, :7]
    return s, a, s_next


def test_fm_shapes_and_constraints() -> None:
    torch.manual_seed(0)
    fm = ForwardModel(SMALL_FM)
    s, a, s_next = random_batch(64)
    fm.fit_normalization(s, a, s_next)
    with torch.no_grad():  # perturb the zero-initialised output layer so the test sees a real network
        fm.head_w.normal_(0, 0.5)
    st, at = torch.as_tensor(s).float(), torch.as_tensor(a).float()
    out = fm(st, at)
    assert out.shape == (64, STATE_DIM)
    for h in STATE_HEADS:
        assert out[:, h.slice].shape == (64, h.size)
        if h.is_quaternion:
            torch.testing.assert_close(out[:, h.slice].norm(dim=-1), torch.ones(64), atol=1e-5, rtol=0)
    prob = fm.predict_state(st, at)[:, STATE["mgt"].slice]
    torch.testing.assert_close(prob, torch.sigmoid(out[:, STATE["mgt"].slice]))
    assert fm(st.view(8, 8, STATE_DIM), at.view(8, 8, ACTION_DIM)).shape == (8, 8, STATE_DIM)


def test_fm_untrained_is_identity_dynamics_and_keeps_sentinel() -> None:
    fm = ForwardModel(SMALL_FM)
    s, a, s_next = random_batch(32, obstacle=False)
    fm.fit_normalization(s, a, s_next)
    out = fm(torch.as_tensor(s).float(), torch.as_tensor(a).float()).detach().double().numpy()
    th = STATE["theta"].slice
    np.testing.assert_allclose(out[:, th], s_next[:, th], atol=1e-5)
    assert (out[:, OBSTACLE_SLICE] == -2.0).all()


def test_im_shapes_and_mean_action_at_init() -> None:
    im = InverseModel(SMALL_IM)
    s, a, s_next = random_batch(50, seed=1)
    im.fit_normalization(s, reduce_state(s_next), a)
    out = im(torch.as_tensor(s).float(), torch.as_tensor(reduce_state(s_next)).float())
    assert out.shape == (50, ACTION_DIM)
    np.testing.assert_allclose(out[0].detach().numpy(), a.mean(axis=0), atol=1e-5)
    assert im(torch.zeros(3, 4, STATE_DIM), torch.zeros(3, 4, REDUCED_DIM)).shape == (3, 4, ACTION_DIM)


def test_normalisation_buffers_in_state_dict() -> None:
    fm = ForwardModel(SMALL_FM)
    keys = set(fm.state_dict())
    assert {"in_norm.mean", "in_norm.std", "res_norm.mean", "res_norm.std"} <= keys
    s, a, s_next = random_batch(40)
    s[:, 0] = 1.0  # a constant column is floored, not divided by zero
    fm.fit_normalization(s, a, s_next)
    assert (fm.in_norm.std > 0).all()
    with pytest.raises(ValueError):
        fm.in_norm.set_stats(torch.zeros(37), torch.zeros(37))


def test_closed_cube_gate_copies_the_cube_and_leaves_other_heads() -> None:
    s, a, s_next = random_batch(48, seed=3)
    s_next[:, STATE["g_xyz"].slice] += 0.01  # moving cubes set a non-zero residual mean and spread
    torch.manual_seed(0)
    gated, plain = ForwardModel(SMALL_FM), ForwardModel(FMConfig(trunk=[32], head_hidden=16, cube_gate=False))
    plain.load_state_dict({k: v for k, v in gated.state_dict().items() if not k.startswith("cube_gate")})
    for fm in (gated, plain):
        fm.fit_normalization(s, a, s_next)
    with torch.no_grad():
        gated.cube_gate.bias.fill_(-60.0)  # gate shut: sigmoid = 1e-26
    st, at = torch.as_tensor(s).float(), torch.as_tensor(a).float()
    out_g, out_p = gated(st, at).detach(), plain(st, at).detach()
    cube = np.r_[STATE["g_xyz"].slice, STATE["g_R"].slice]
    ref = torch.as_tensor(s[:, cube]).float()
    torch.testing.assert_close(out_g[:, cube[:3]], ref[:, :3], atol=1e-6, rtol=0)
    torch.testing.assert_close(out_g[:, cube[3:]], torch.nn.functional.normalize(ref[:, 3:], dim=-1))
    assert (out_p[:, cube[:3]] - ref[:, :3]).abs().max() > 5e-3  # ungated: the residual mean is added
    others = np.setdiff1d(np.arange(STATE_DIM), cube)
    torch.testing.assert_close(out_g[:, others], out_p[:, others])
    assert not any(k.startswith("cube_gate") for k in plain.state_dict())
