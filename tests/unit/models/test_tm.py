"""TrajectoryModel: shapes, unit quaternions, blend/copy parameterisation, checkpoint round trip, plan()."""

from __future__ import annotations

import numpy as np
import torch

from neuroplan.codec import OBSTACLE_SLICE, QUAT_HEADS, STATE
from neuroplan.config import SceneConfig, TMConfig, VariantConfig
from neuroplan.models.tm import TrajectoryModel
from neuroplan.models.tm_inference import load_tm, plan, save_tm


def _queries(B: int, seed: int = 0) -> tuple[torch.Tensor, torch.Tensor]:
    g = torch.Generator().manual_seed(seed)
    s0, sT = torch.randn(B, 29, generator=g), torch.randn(B, 29, generator=g)
    for h in QUAT_HEADS:
        s0[:, h.slice] = torch.nn.functional.normalize(s0[:, h.slice], dim=-1)
        sT[:, h.slice] = s0[:, h.slice] if h.name != "ef_R" else sT[:, h.slice]
    s0[: B // 2, OBSTACLE_SLICE] = -2.0  # first half without obstacle
    sT[: B // 2, OBSTACLE_SLICE] = -2.0
    s0[:, STATE["mgt"].slice], sT[:, STATE["mgt"].slice] = 0.0, 1.0
    th = STATE["theta"].slice
    s0[:, th], sT[:, th] = s0[:, th].clamp(-1.5, 1.5), sT[:, th].clamp(-1.5, 1.5)  # inside the limits
    return s0, sT


def _model(n_timesteps: int = 7) -> TrajectoryModel:
    torch.manual_seed(0)
    return TrajectoryModel(n_gru=2, d_gru=16, d_shared=8, n_timesteps=n_timesteps)


def test_shapes_unit_quaternions_and_sentinel() -> None:
    model = _model()
    s0, sT = _queries(6)
    out = model(s0, sT)
    assert out.shape == (6, 7, 29)
    for h in QUAT_HEADS:
        norms = out[3:, :, h.slice].norm(dim=-1)  # obstacle rows: every quaternion slot unit
        torch.testing.assert_close(norms, torch.ones_like(norms))
    torch.testing.assert_close(out[:, :, STATE["ef_R"].slice].norm(dim=-1), torch.ones(6, 7))
    assert torch.all(out[:3, :, OBSTACLE_SLICE] == -2.0)  # no-obstacle queries keep the sentinel


def test_untrained_model_is_near_the_start_goal_blend() -> None:
    model = _model(n_timesteps=9)
    s0, sT = _queries(4)
    out = model(s0, sT).detach()
    th = STATE["theta"].slice
    alpha = torch.arange(1, 10) / 10
    blend = (1 - alpha)[None, :, None] * s0[:, None, th] + alpha[None, :, None] * sT[:, None, th]
    assert (out[..., th] - blend).abs().max() < 0.1
    g = STATE["g_xyz"].slice
    assert (out[..., g] - s0[:, None, g]).abs().max() < 0.1


def test_normalisation_is_stored_and_checkpoint_round_trips(tmp_path) -> None:
    model = _model()
    s0, sT = _queries(8)
    model.set_normalisation(s0.numpy(), sT.numpy())
    assert "in_norm.mean" in model.state_dict() and "in_norm.std" in model.state_dict()
    path = tmp_path / "tm.pt"
    save_tm(path, model, {"phase": "rectify"}, scene=SceneConfig())
    tm_cfg = TMConfig(n_timesteps=7, d_shared=8)
    loaded = load_tm(path, tm_cfg, VariantConfig(n_gru=2, d_gru=16))
    torch.testing.assert_close(loaded(s0, sT), model.eval()(s0, sT))


def test_plan_shapes_probabilities_and_numpy() -> None:
    model = _model()
    s0, sT = _queries(5)
    out = plan(model, s0.numpy().astype(np.float64), sT.numpy().astype(np.float64))
    assert isinstance(out, np.ndarray) and out.shape == (5, 7, 29)
    mgt = out[..., STATE["mgt"].slice]
    assert np.all((mgt >= 0) & (mgt <= 1))
    np.testing.assert_allclose(np.linalg.norm(out[..., STATE["ef_R"].slice], axis=-1), 1.0, atol=1e-5)
    t = plan(model, s0, sT)
    assert isinstance(t, torch.Tensor) and not t.requires_grad and model.training


def test_theta_stays_inside_the_joint_limits_and_is_the_prediction_well_inside() -> None:
    from neuroplan.codec import THETA_LOWER, THETA_UPPER
    from neuroplan.models.tm import LIMIT_MARGIN, soft_bound

    lo, hi = torch.as_tensor(THETA_LOWER), torch.as_tensor(THETA_UPPER)
    x = torch.linspace(-10, 10, 2001)[:, None].expand(-1, 7).double()
    y = soft_bound(x, lo, hi, LIMIT_MARGIN)
    assert bool(((y >= lo) & (y <= hi)).all())
    inside = (x >= lo + LIMIT_MARGIN) & (x <= hi - LIMIT_MARGIN)
    assert torch.equal(y[inside], x[inside])
    x.requires_grad_(True)
    soft_bound(x, lo, hi, LIMIT_MARGIN).sum().backward()
    assert bool((x.grad > 0).all())  # never a flat region: training can always pull it back


def test_obstacle_matrix_input_is_the_box_rotation_and_round_trips(tmp_path) -> None:
    from scipy.spatial.transform import Rotation

    from neuroplan.models.tm import obstacle_matrix_features

    s0, sT = _queries(6)
    q = torch.nn.functional.normalize(torch.randn(6, 4, generator=torch.Generator().manual_seed(3)), dim=-1)
    s0[3:, STATE["o_R"].slice] = q[3:]  # rows 3..5 have an obstacle, 0..2 the sentinel
    feats = obstacle_matrix_features(s0.double())
    want = Rotation.from_quat(q[3:].double().numpy()).as_matrix().reshape(3, 9)  # scipy: xyzw
    np.testing.assert_allclose(feats[3:].numpy(), want, atol=1e-9)
    assert torch.equal(feats[:3], torch.zeros(3, 9, dtype=feats.dtype))
    model = TrajectoryModel(1, 8, 8, 5, obstacle_matrix=1)
    model.set_normalisation(s0.numpy(), sT.numpy())
    assert model.in_norm.mean.shape == (67,)
    save_tm(tmp_path / "m.pt", model, scene=SceneConfig())
    cfg = TMConfig(n_timesteps=5, d_shared=8, obstacle_input="matrix")
    loaded = load_tm(tmp_path / "m.pt", cfg, VariantConfig(n_gru=1, d_gru=8))
    torch.testing.assert_close(loaded(s0, sT), model.eval()(s0, sT))


def test_plain_output_predicts_theta_itself_inside_the_limits_and_round_trips(tmp_path) -> None:
    from neuroplan.codec import THETA_LOWER, THETA_UPPER

    torch.manual_seed(0)
    model = TrajectoryModel(1, 8, 8, 5, plain_output=1)
    s0, sT = _queries(6)
    th = STATE["theta"].slice
    out = model(s0, sT).detach()
    alpha = (torch.arange(1, 6) / 6)[None, :, None]
    blend = (1 - alpha) * s0[:, None, th] + alpha * sT[:, None, th]
    # The heads start from a standard init, not at the blend: theta no longer follows the queries.
    assert (out[..., th] - blend).abs().max() > 0.3
    lo, hi = torch.as_tensor(THETA_LOWER), torch.as_tensor(THETA_UPPER)
    assert bool(((out[..., th] >= lo) & (out[..., th] <= hi)).all())
    g = STATE["g_xyz"].slice
    assert (out[..., g] - s0[:, None, g]).abs().max() < 0.1  # the scene heads still copy s_0
    model.set_normalisation(s0.numpy(), sT.numpy())
    save_tm(tmp_path / "m.pt", model, scene=SceneConfig())
    loaded = load_tm(
        tmp_path / "m.pt",
        TMConfig(n_timesteps=5, d_shared=8, output="plain"),
        VariantConfig(n_gru=1, d_gru=8),
    )
    torch.testing.assert_close(loaded(s0, sT), model.eval()(s0, sT))


def test_obstacle_line_features_see_the_way_from_the_box_and_round_trip(tmp_path) -> None:
    from neuroplan.models.tm import LINE_POINTS, obstacle_line_features

    s0, sT = _queries(4)
    ef, o_xyz, o_r = STATE["ef_xyz"].slice, STATE["o_xyz"].slice, STATE["o_R"].slice
    s0[:, ef], sT[:, ef] = torch.tensor([0.0, -0.4, 0.5]), torch.tensor([0.0, 0.4, 0.5])
    s0[2:, o_xyz] = torch.tensor([0.0, 0.0, 0.5])  # on the segment's midpoint
    s0[2, o_r] = torch.tensor([0.0, 0.0, 0.0, 1.0])
    s0[3, o_r] = torch.tensor([0.0, 0.0, 1.0, 0.0])  # the same box turned by 180 degrees about z
    f = obstacle_line_features(s0, sT, LINE_POINTS).view(4, LINE_POINTS, 3)
    assert torch.all(f[:2] == 0)  # no box: zeros
    torch.testing.assert_close(f[2], f[3])  # a symmetric pose of the box: the same features
    y = torch.tensor([(k + 0.5) / LINE_POINTS * 0.8 - 0.4 for k in range(LINE_POINTS)])
    torch.testing.assert_close(f[2, :, 1], y.abs())  # the way runs along the box's y axis, through it
    assert torch.all(f[2, :, 0] == 0) and torch.all(f[2, :, 2] == 0)
    torch.manual_seed(0)
    model = TrajectoryModel(n_gru=1, d_gru=16, d_shared=8, n_timesteps=5, obstacle_line=LINE_POINTS)
    model.set_normalisation(s0, sT)
    cfg = TMConfig(n_timesteps=5, d_shared=8, obstacle_input="line")
    variant = VariantConfig(n_gru=1, d_gru=16)
    save_tm(tmp_path / "tm.pt", model, scene=SceneConfig())
    back = load_tm(tmp_path / "tm.pt", cfg, variant)
    torch.testing.assert_close(back(s0, sT), model(s0, sT))
    assert "obstacle_line" not in _model().config()  # earlier models' checkpoints keep their bytes


def test_a_variant_encoding_overrides_the_shared_one() -> None:
    from neuroplan.models.tm import LINE_POINTS
    from neuroplan.models.tm_inference import tm_model_config

    quat, matrix = TMConfig(obstacle_input="quat"), TMConfig(obstacle_input="matrix")
    own = VariantConfig(obstacle_input="line")
    assert tm_model_config(quat, own)["obstacle_line"] == LINE_POINTS
    assert tm_model_config(matrix, own)["obstacle_matrix"] == 0  # the variant's, not tm's
    shared = VariantConfig()  # obstacle_input "tm"
    assert tm_model_config(matrix, shared)["obstacle_matrix"] == 1
    assert "obstacle_line" not in tm_model_config(quat, shared)
