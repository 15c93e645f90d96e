"""TM training phases on a tiny synthetic D3: losses fall, pass-through, checkpoints, seeding, NaN guard."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import torch
from torch import nn

from neuroplan.codec import OBSTACLE_SLICE, REDUCED_INDEX, STATE, encode_state
from neuroplan.config import SceneConfig, TMConfig, VariantConfig
from neuroplan.data.tables import Trajectories
from neuroplan.errors import TrainingError
from neuroplan.evaluation.geometric import tm_eval_fn
from neuroplan.models.tm_inference import load_tm
from neuroplan.training.tm import fit_tm_phase, new_tm, train_tm_phase
from neuroplan.training.tm_objectives import phase_loss, resample_all, resample_trajectory

_TH, _MGT, _EF = STATE["theta"].slice, STATE["mgt"].slice, STATE["ef_xyz"].slice
A = torch.tensor(np.random.default_rng(0).normal(scale=0.05, size=(3, 7)))


class ToyFM(nn.Module):
    """theta' = theta + dtheta, ef_xyz = A theta', everything else copied."""

    def __init__(self) -> None:
        super().__init__()
        self.A = nn.Parameter(A.float().clone())

    def predict_state(self, s: torch.Tensor, a: torch.Tensor) -> torch.Tensor:  # (B, 29), (B, 8)
        theta = s[:, _TH] + a[:, :7]
        ef = theta @ self.A.T
        mgt = (s[:, _MGT] + a[:, 7:]).clamp(0, 1)
        return torch.cat([theta, mgt, ef, s[:, _EF.stop :]], dim=1)


class ToyIM(nn.Module):
    """Minimum-norm joint step that moves the EE to the target: dtheta = pinv(A) (ef' - ef)."""

    def __init__(self) -> None:
        super().__init__()
        self.A = nn.Parameter(A.float().clone())

    def forward(self, s: torch.Tensor, s_next_reduced: torch.Tensor) -> torch.Tensor:  # -> (B, 8)
        ef_next = s_next_reduced[:, :3]
        assert int(REDUCED_INDEX[0]) == _EF.start
        dtheta = (ef_next - s[:, _EF]) @ torch.linalg.pinv(self.A).T
        return torch.cat([dtheta, torch.zeros_like(dtheta[:, :1])], dim=1)


def toy_d3(n: int = 24, seed: int = 0) -> Trajectories:
    rng = np.random.default_rng(seed)
    An = A.numpy()
    states = []
    for i in range(n):
        th0, thT = rng.uniform(-1, 1, 7), rng.uniform(-1, 1, 7)
        L = int(rng.integers(6, 15))
        obs = (np.array([0.5, 0.1, 0.1]), np.array([0, 0, 0, 1.0])) if i % 2 else (None, None)
        rows = []
        for j, u in enumerate(np.linspace(0, 1, L)):
            th = (1 - u) * th0 + u * thT
            rows.append(
                encode_state(
                    th, float(j == L - 1), An @ th, [0, 1, 0, 0], [0.6, 0, 0.025], [0, 0, 0, 1], *obs
                )
            )
        states.append(np.stack(rows))
    actions = [np.zeros((len(s) - 1, 8)) for s in states]
    return Trajectories(np.arange(n), np.arange(n) % 2 == 1, states, actions)


# keep_best off: these tests follow the training loss to the last epoch.
SCENE = SceneConfig()
TM_CFG = TMConfig(
    n_timesteps=8, d_shared=16, lr=3e-3, batch_size=8, eval_every=2, eval_queries=6, keep_best=False
)
VARIANT = VariantConfig(n_gru=1, d_gru=24, rectify_prior_scale=0.5)


def _full_loss(phase: str, model: nn.Module, d3: Trajectories) -> float:
    """The phase's loss on the whole of ``d3`` in one batch (deterministic: eval mode, no grad)."""
    s0, sT = (torch.as_tensor(x, dtype=torch.float32) for x in d3.endpoints())
    gt = torch.as_tensor(resample_all(d3.states, TM_CFG.n_timesteps), dtype=torch.float32)
    with torch.no_grad():
        loss, _ = phase_loss(phase, model(s0, sT), s0, sT, TM_CFG, VARIANT, gt, ToyFM(), ToyIM())
    return float(loss)


@pytest.mark.parametrize("phase", ["supervised", "priors", "rectify"])
def test_each_phase_lowers_its_loss(phase: str) -> None:
    d3 = toy_d3()
    model = new_tm(TM_CFG, VARIANT, d3)
    before = _full_loss(phase, model, d3)
    logged: list[tuple[dict, int]] = []
    summary = fit_tm_phase(
        phase,
        model,
        d3,
        ToyFM(),
        ToyIM(),
        TM_CFG,
        VARIANT,
        epochs=12,
        eval_fn=tm_eval_fn(toy_d3(8, 1), TM_CFG.eval_queries, TM_CFG.eval_every, 12),
        on_metrics=lambda m, s: logged.append((m, s)),
        progress=False,
    )
    assert len(summary["loss_history"]) == 12 and np.all(np.isfinite(summary["loss_history"]))
    # Validation on held-out D3 trajectories: logged before training and after every epoch.
    assert len(summary["val_history"]) == 13 and summary["n_val"] >= 1
    assert [s for m, s in logged if f"tm/{phase}/val_loss" in m] == list(range(13))
    after = _full_loss(phase, model, d3)
    assert after < 0.9 * before, (before, after)
    evals = [m for m, _ in logged if any(k.startswith("tm_eval/") for k in m)]
    assert (
        len(evals) == 6
        and "tm_eval/obstacle/d_goal" in evals[-1]
        and "tm_eval/no_obstacle/angle_mean" in evals[-1]
    )
    assert summary["eval"]["all/n"] == 6
    assert [s for m, s in logged if f"tm/{phase}/loss" in m] == list(range(1, 13))


def test_phases_chain_through_checkpoints_and_zero_epochs_pass_through(tmp_path) -> None:
    d3 = toy_d3(12)
    p0 = tmp_path / "supervised.pt"
    s = train_tm_phase(
        "supervised", None, d3, None, None, TM_CFG, VARIANT, 0, None, None, p0, progress=False, scene=SCENE
    )
    assert s["epochs"] == 0 and p0.is_file()
    fresh = load_tm(p0, TM_CFG, VARIANT)
    p1 = tmp_path / "rectify.pt"
    train_tm_phase(
        "rectify", p0, d3, ToyFM(), ToyIM(), TM_CFG, VARIANT, 2, None, None, p1, progress=False, scene=SCENE
    )
    p2 = tmp_path / "passthrough.pt"
    train_tm_phase(
        "priors", p1, d3, None, None, TM_CFG, VARIANT, 0, None, None, p2, progress=False, scene=SCENE
    )
    s0, sT = (torch.as_tensor(x, dtype=torch.float32) for x in d3.endpoints())
    a, b = load_tm(p1)(s0, sT), load_tm(p2)(s0, sT)
    torch.testing.assert_close(a, b)
    assert not torch.allclose(a, fresh(s0, sT))


def test_training_is_seeded() -> None:
    d3 = toy_d3(12)
    runs = [
        fit_tm_phase(
            "priors", new_tm(TM_CFG, VARIANT, d3), d3, None, None, TM_CFG, VARIANT, 2, progress=False
        )
        for _ in range(2)
    ]
    assert runs[0]["loss_history"] == runs[1]["loss_history"]


def test_non_finite_data_or_loss_is_a_training_error() -> None:
    d3 = toy_d3(8)
    d3.states[0][1:-1, 0] = np.nan  # poisons the resampled ground truth
    with pytest.raises(TrainingError, match="ground truth contain non-finite"):
        fit_tm_phase(
            "supervised", new_tm(TM_CFG, VARIANT, d3), d3, None, None, TM_CFG, VARIANT, 1, progress=False
        )
    d3 = toy_d3(8)
    model = new_tm(TM_CFG, VARIANT, d3)
    with torch.no_grad():
        model.shared.weight[0, 0] = float("nan")  # the loop's guard: a non-finite loss stops training
    with pytest.raises(TrainingError, match="not finite"):
        fit_tm_phase("supervised", model, d3, None, None, TM_CFG, VARIANT, 1, progress=False)


def test_phase_trains_on_the_device_it_is_given() -> None:
    d3 = toy_d3(8)
    dev = "cuda" if torch.cuda.is_available() else "cpu"
    model, fm, im = new_tm(TM_CFG, VARIANT, d3), ToyFM(), ToyIM()
    fit_tm_phase("rectify", model, d3, fm, im, TM_CFG, VARIANT, 1, progress=False, device=dev)
    assert {p.device.type for m in (model, fm, im) for p in m.parameters()} == {dev}


def test_resampling() -> None:
    states = toy_d3(1).states[0]
    L = len(states)
    out = resample_trajectory(states, 8)
    assert out.shape == (8, 29)
    u = np.arange(1, 9) / 9
    th0, thT = states[0, _TH], states[-1, _TH]
    np.testing.assert_allclose(out[:, _TH], (1 - u)[:, None] * th0 + u[:, None] * thT, atol=1e-9)
    assert np.all(out[:, _MGT] == 0.0)  # the magnet switches on only at s_T
    np.testing.assert_allclose(np.linalg.norm(out[:, STATE["ef_R"].slice], axis=-1), 1.0)
    assert np.all(out[:, OBSTACLE_SLICE] == states[0, OBSTACLE_SLICE])
    assert L >= 6


class ToyCollisionFM(ToyFM):
    """ToyFM plus a collision head that fires near a joint-space 'box' at theta = 0 (a ball of 0.5)."""

    def collision_logit(self, s: torch.Tensor, a: torch.Tensor) -> torch.Tensor:  # (..., 29), (..., 8)
        theta_next = s[..., _TH] + a[..., :7]
        return 8.0 * (0.25 - theta_next.pow(2).sum(-1))


def test_collision_term_pushes_the_proposal_out_of_the_box() -> None:
    """TM6: rectification + w_col * L_col lowers the predicted collision probability of the plans,
    and more than rectification alone does."""
    from neuroplan.training.tm_objectives import collision_loss

    d3 = toy_d3(16)
    for st in d3.states:  # start and goal on opposite sides of the ball: the straight line crosses it
        st[0, _TH], st[-1, _TH] = -0.6, 0.6
    s0, sT = (torch.as_tensor(x, dtype=torch.float32) for x in d3.endpoints())
    fm = ToyCollisionFM()
    col = {}
    for w_col in (0.0, 5.0):
        variant = VariantConfig(n_gru=1, d_gru=24, w_col=w_col)
        model = new_tm(TM_CFG, variant, d3)
        with torch.no_grad():
            before = float(collision_loss(model(s0, sT), s0, sT, fm))
        fit_tm_phase("rectify", model, d3, fm, ToyIM(), TM_CFG, variant, 15, progress=False)
        with torch.no_grad():
            col[w_col] = float(collision_loss(model(s0, sT), s0, sT, fm))
    assert before > 0.2  # the untrained TM proposes the straight line through the ball
    assert col[5.0] < 0.5 * before and col[5.0] < col[0.0], (before, col)


def test_a_phase_without_epochs_needs_no_fm_and_passes_the_model_through() -> None:
    d3 = toy_d3(8)
    model = new_tm(TM_CFG, VARIANT, d3)
    before = {k: v.clone() for k, v in model.state_dict().items()}
    s = fit_tm_phase("rectify", model, d3, None, None, TM_CFG, VARIANT, 0, progress=False)
    assert s["epochs"] == 0 and all(torch.equal(before[k], v) for k, v in model.state_dict().items())


def test_keep_best_ends_the_phase_on_its_best_validation_epoch() -> None:
    import dataclasses

    from neuroplan.training.fm_im import split_by_setup
    from neuroplan.training.tm import phase_train_config

    d3 = toy_d3(24)
    cfg = dataclasses.replace(TM_CFG, keep_best=True, lr=3e-2)  # a high rate: val loss jumps around
    runs = {}
    for keep in (True, False):
        model = new_tm(cfg, VARIANT, d3)
        out = fit_tm_phase(
            "supervised", model, d3, None, None, dataclasses.replace(cfg, keep_best=keep), VARIANT, 8,
            progress=False,
        )  # fmt: skip
        runs[keep] = (model, out["val_history"])
    assert runs[True][1] == runs[False][1]  # the same run; only the weights it ends on differ
    history = runs[True][1]
    assert min(history[1:]) < history[-1], "the toy run should not end on its best epoch"
    _, va = split_by_setup(
        np.asarray(d3.traj_id), cfg.val_fraction, phase_train_config(cfg, "supervised", 8).seed
    )
    val = d3.subset(va)
    assert _full_loss("supervised", runs[True][0], val) == pytest.approx(min(history), rel=1e-4)
    assert _full_loss("supervised", runs[False][0], val) == pytest.approx(history[-1], rel=1e-4)


class ConstantHead(nn.Module):
    """A collision head that says p = sigmoid(1) everywhere."""

    def __init__(self) -> None:
        super().__init__()
        self.b = nn.Parameter(torch.ones(()))

    def collision_logit(self, s: torch.Tensor, a: torch.Tensor) -> torch.Tensor:  # noqa: ARG002 (interface)
        return self.b + 0.0 * s[..., 0]


def test_joint_keeping_rectification_with_the_contact_head_trains() -> None:
    from neuroplan.training.joint_keeping import Tracking, rectify_with

    d3 = toy_d3()
    track = Tracking(dq_max=0.0625, tool_offset=0.105, repeats=2, tol=0.02)

    def rectifier(pred, s0, fm, stop_gradient):
        return rectify_with("contact_track", pred, s0, fm, None, track, stop_gradient, ConstantHead())

    variant = dataclasses.replace(
        VARIANT, rectification="contact_track", collision_head="contact", w_col=1.0, rectify_epochs=2
    )
    model = new_tm(TM_CFG, variant, d3)
    s0, sT = (torch.as_tensor(x, dtype=torch.float32) for x in d3.endpoints())
    _, logs = phase_loss(
        "rectify", model(s0, sT), s0, sT, TM_CFG, variant, None, ToyFM(), None, rectifier, ConstantHead()
    )
    assert float(logs["l_col"]) == pytest.approx(float(torch.sigmoid(torch.tensor(1.0))))
    with pytest.raises(ValueError, match="contact / rectification: contact_track needs its"):
        fit_tm_phase(
            "rectify", model, d3, ToyFM(), None, TM_CFG, variant, 1, progress=False, rectifier=rectifier
        )
    s = fit_tm_phase(
        "rectify",
        model,
        d3,
        ToyFM(),
        None,
        TM_CFG,
        variant,
        2,
        progress=False,
        rectifier=rectifier,
        contact=ConstantHead(),
    )
    assert np.isfinite(s["final_loss"])


def test_a_distance_variant_weighs_the_head_it_is_given_in_the_papers_rectification() -> None:
    """``collision_head: distance`` (TM6, TM6A): the head passed as ``contact`` is the one L_col
    averages, beside the FM/IM recursion; without it the phase refuses to start."""
    d3 = toy_d3()
    variant = dataclasses.replace(VARIANT, collision_head="distance", w_col=1.0, rectify_epochs=2)
    model = new_tm(TM_CFG, variant, d3)
    s0, sT = (torch.as_tensor(x, dtype=torch.float32) for x in d3.endpoints())
    _, logs = phase_loss(
        "rectify", model(s0, sT), s0, sT, TM_CFG, variant, None, ToyFM(), ToyIM(), None, ConstantHead()
    )
    assert float(logs["l_col"]) == pytest.approx(float(torch.sigmoid(torch.tensor(1.0))))
    with pytest.raises(ValueError, match="distance / rectification: recursive needs its"):
        fit_tm_phase("rectify", model, d3, ToyFM(), ToyIM(), TM_CFG, variant, 1, progress=False)
