"""neuroplan.Planner on arrays: the same plans as `neuroplan plan` writes; `--verify` plans are free
of box, table and self contact and inside the joint limits by PyBullet's ground truth; a start
inside the clearance but not in contact is planned; checkpoints carry their scene."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

import neuroplan
from neuroplan.cli import app
from neuroplan.codec import THETA_LOWER, THETA_UPPER
from neuroplan.config import SceneConfig, TMConfig, VariantConfig, to_dict
from neuroplan.errors import ArtifactError, NeuroplanError
from neuroplan.inference.batch import read_plans
from neuroplan.inference.queries import write_queries
from neuroplan.models.tm_inference import save_tm
from neuroplan.planning import densify, interpolate
from neuroplan.sim import Scene, Setup, sample_setup
from neuroplan.training.tm import new_tm

CFG = SceneConfig()  # the tiny profile's scene is the default one
N_FRESH = 200  # fresh queries of the ground-truth test


def _tm_file(path: Path, **save) -> Path:
    """A tiny TM (random weights: its plans need repairs, which the verify path must handle)."""
    save_tm(path, new_tm(TMConfig(n_timesteps=5, d_shared=8), VariantConfig(n_gru=1, d_gru=8)), **save)
    return path


@pytest.fixture(scope="module")
def model(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return _tm_file(tmp_path_factory.mktemp("tm") / "model.pt", scene=CFG)


@pytest.fixture(scope="module")
def planner(model: Path) -> neuroplan.Planner:
    with neuroplan.Planner.load(model.parent) as p:
        yield p


def _arrays(setups: list[Setup]) -> tuple:
    """(theta_start, goal_xyz, goal_quat, (obstacle xyz, quat) with NaN rows for none)."""
    nan3, nan4 = np.full(3, np.nan), np.full(4, np.nan)
    obs = [(s.obstacle_xyz, s.obstacle_quat) if s.has_obstacle else (nan3, nan4) for s in setups]
    return (
        np.stack([s.theta0 for s in setups]),
        np.stack([s.goal_xyz for s in setups]),
        np.stack([s.goal_quat for s in setups]),
        (np.stack([o[0] for o in obs]), np.stack([o[1] for o in obs])),
    )


def _rows(setups: list[Setup]) -> list[dict]:
    return [
        {"query_id": i, "theta_start": s.theta0, "goal_xyz": s.goal_xyz, "goal_quat": s.goal_quat,
         "obstacle_xyz": s.obstacle_xyz, "obstacle_quat": s.obstacle_quat}
        for i, s in enumerate(setups)
    ]  # fmt: skip


@pytest.fixture(scope="module")
def fresh(scene: Scene) -> list[Setup]:
    """Fresh tiny-profile queries (seeds no dataset uses), 3 in 4 with a box."""
    return [
        sample_setup(scene, np.random.default_rng([28, i]), with_obstacle=i % 4 != 0) for i in range(N_FRESH)
    ]


@pytest.mark.parametrize("verify", [False, True])
def test_arrays_give_the_paths_neuroplan_plan_writes(
    planner: neuroplan.Planner, model: Path, fresh: list[Setup], tmp_path: Path, verify: bool, scene: Scene
) -> None:
    setups = fresh[:6]
    plans = planner.plan(*_arrays(setups), verify=verify)
    write_queries(tmp_path / "q.parquet", _rows(setups))
    args = ["plan", "--model", str(model), "--queries", str(tmp_path / "q.parquet"),
            "--out", str(tmp_path / "p.parquet"), "--params", str(tmp_path / "none.yaml")]  # fmt: skip
    res = CliRunner().invoke(app, args + (["--verify"] if verify else []))
    assert res.exit_code == 0, res.output
    df = read_plans(tmp_path / "p.parquet").to_pandas()
    for i, p in enumerate(plans):
        rows = df[df.query_id == i]
        by = rows.solved_by.iloc[0]
        assert p.status == rows.status.iloc[0] and p.solved_by == (by if isinstance(by, str) else None)
        assert p.ok == (p.status.startswith("ok") or not verify)
        np.testing.assert_array_equal(np.stack(rows.theta), p.path)
        np.testing.assert_array_equal(np.stack(rows.ef_xyz), p.ef_xyz)
        np.testing.assert_array_equal(rows.mgt.to_numpy(), p.mgt)
        if verify and p.ok:  # the path's EE points: PyBullet's FK; its env-step schedule
            np.testing.assert_allclose(p.ef_xyz, [scene.fk(q)[0] for q in p.path], rtol=0, atol=1e-6)
            np.testing.assert_array_equal(p.waypoints, planner.hybrid.schedule(setups[i], p.path))
            assert np.abs(np.diff(p.waypoints, axis=0)).max() <= planner.scene_cfg.dq_max + 1e-12
        else:
            assert p.waypoints is None
    single = planner.plan(*(x[0] for x in _arrays(setups)[:3]), obstacle=None, verify=False)
    assert isinstance(single, neuroplan.Plan) and single.path.shape == (5, 7)


def _in_contact(scene: Scene, q: np.ndarray) -> bool:
    """PyBullet's ground truth at ``q`` (7,): box contact, table or self contact, or beyond the limits."""
    outside = bool(np.any(q < THETA_LOWER) or np.any(q > THETA_UPPER))
    return outside or scene.penetrates(q) or not scene.collision_free(q, 0.0)


def test_verified_plans_are_contact_free_by_pybullet(
    model: Path, scene: Scene, fresh: list[Setup], tmp_path: Path
) -> None:
    write_queries(tmp_path / "q.parquet", _rows(fresh))
    args = ["plan", "--model", str(model), "--queries", str(tmp_path / "q.parquet"), "--verify",
            "--out", str(tmp_path / "p.parquet"), "--params", str(tmp_path / "none.yaml")]  # fmt: skip
    res = CliRunner().invoke(app, args)
    assert res.exit_code == 0, res.output
    df = read_plans(tmp_path / "p.parquet").to_pandas()
    solved = 0
    for i, s in enumerate(fresh):
        rows = df[df.query_id == i]
        if not rows.status.iloc[0].startswith("ok"):
            assert rows.status.iloc[0] in ("timeout", "failed"), rows.status.iloc[0]  # sampled ends are valid
            continue
        solved += 1
        path = np.stack(rows.theta)
        assert np.allclose(path[0], s.theta0) and np.allclose(path[-1], s.theta_goal)
        scene.load_setup(s)
        dense = densify(path, 0.01)
        assert not any(_in_contact(scene, q) for q in dense), f"query {i}"
        assert all(scene.clear_of_obstacle(q) for q in dense)  # sampled ends keep the clearance
    assert solved >= 0.9 * N_FRESH


def _start_inside_clearance(scene: Scene) -> tuple[Setup, np.ndarray]:
    """An obstacle setup and a start on its start-goal line 0.5-1.5 cm from the box (PyBullet)."""
    for seed in range(300):
        s = sample_setup(scene, np.random.default_rng([2801, seed]), with_obstacle=True)
        scene.load_setup(s)
        for q in interpolate(s.theta0, s.theta_goal, dq_max=0.005):
            if 0.005 < scene.obstacle_distance(q) < 0.015 and scene.collision_free(q, 0.0):
                return s, q
    raise AssertionError("no sampled line passes 0.5-1.5 cm from the box")


def test_a_start_inside_the_clearance_is_planned(planner: neuroplan.Planner, scene: Scene) -> None:
    s, start = _start_inside_clearance(scene)
    p = planner.plan(
        start, s.goal_xyz, s.goal_quat, (s.obstacle_xyz, s.obstacle_quat), theta_goal=s.theta_goal
    )
    assert p.ok and p.solved_by is not None, p.status
    scene.load_setup(s)
    dense = densify(p.path, 0.01)
    assert not any(_in_contact(scene, q) for q in dense)
    away = dense[np.abs(dense - start).max(axis=1) > 0.2]  # 0.2 rad x 0.15 m/rad: the funnel is back at 2 cm
    assert all(scene.clear_of_obstacle(q) for q in away)
    inside = next(q for q in interpolate(s.theta0, s.theta_goal, dq_max=0.005) if scene.penetrates(q))
    bad = planner.plan(
        inside, s.goal_xyz, s.goal_quat, (s.obstacle_xyz, s.obstacle_quat), theta_goal=s.theta_goal
    )
    assert bad.status == "invalid_start" and bad.path is None


def test_checkpoints_carry_their_scene(tmp_path: Path) -> None:
    old = _tm_file(tmp_path / "old.pt", scene=CFG)
    other = SceneConfig(tool_length=0.08)
    with pytest.raises(ArtifactError, match=r"trained in a scene with tool_length=0\.06, not 0\.08"):
        neuroplan.Planner.load(old, scene=other, warm_up=False)
    with neuroplan.Planner.load(old, warm_up=False) as p:
        assert to_dict(p.scene_cfg) == to_dict(CFG)
    with pytest.raises(NeuroplanError, match="theta_start has shape"):
        p.plan(np.zeros(6), np.zeros(3), np.array([0, 0, 0, 1.0]))


def test_a_checkpoint_without_a_scene_needs_one(tmp_path: Path, model: Path) -> None:
    import torch

    from neuroplan.models.checkpoint import content_sha256
    from neuroplan.models.tm_inference import SCENE_KEY

    payload = torch.load(model, weights_only=True)
    del payload["extra"][SCENE_KEY]
    # A sound checkpoint (its checksum rewritten) that lacks only the scene.
    payload["sha256"] = content_sha256(
        payload["kind"], payload["model_cfg"], payload["extra"], payload["state_dict"]
    )
    torch.save(payload, tmp_path / "legacy.pt")
    with pytest.raises(ArtifactError, match="does not record the scene it was trained in"):
        neuroplan.Planner.load(tmp_path / "legacy.pt", warm_up=False)
    with neuroplan.Planner.load(tmp_path / "legacy.pt", scene=CFG, warm_up=False) as p:
        assert to_dict(p.scene_cfg) == to_dict(CFG)


def test_import_neuroplan_stays_light() -> None:
    import subprocess
    import sys

    code = (
        "import sys, neuroplan; neuroplan.Planner; print('torch' in sys.modules, 'pybullet' in sys.modules)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.split() == ["False", "False"]  # both load when a Planner is loaded, not on import
