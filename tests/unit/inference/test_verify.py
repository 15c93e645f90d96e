"""`neuroplan plan --verify`: every solved query's path is clear of the box (PyBullet), a query with a
start inside the box gets "invalid_start" and a NaN row; the status columns are validated."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from typer.testing import CliRunner

from neuroplan.cli import app
from neuroplan.config import PlannerConfig, SceneConfig, TMConfig, VariantConfig
from neuroplan.errors import ArtifactError
from neuroplan.inference.batch import PLAN_SCHEMA, plan_metadata, plan_queries, read_plans
from neuroplan.inference.queries import write_queries
from neuroplan.models.tm_inference import save_tm
from neuroplan.planning import densify, interpolate
from neuroplan.sim import Scene, Setup, sample_setup
from neuroplan.training.tm import new_tm

CFG = SceneConfig()


def _row(qid: int, s: Setup, theta_start: np.ndarray | None = None) -> dict:
    return {
        "query_id": qid,
        "theta_start": s.theta0 if theta_start is None else theta_start,
        "goal_xyz": s.goal_xyz,
        "goal_quat": s.goal_quat,
        "obstacle_xyz": s.obstacle_xyz,
        "obstacle_quat": s.obstacle_quat,
        "theta_goal": s.theta_goal,
    }


def _inside_start(scene: Scene) -> tuple[Setup, np.ndarray]:
    """An obstacle setup and a configuration inside its box (on the start-goal joint line)."""
    for seed in range(100, 300):
        s = sample_setup(scene, np.random.default_rng(seed), with_obstacle=True)
        scene.load_setup(s)
        inside = [q for q in interpolate(s.theta0, s.theta_goal, dq_max=0.01) if scene.penetrates(q)]
        if inside:
            return s, inside[len(inside) // 2]
    raise AssertionError("no sampled setup's straight line enters the box")


@pytest.fixture(scope="module")
def setups(scene: Scene) -> list[Setup]:
    return [sample_setup(scene, np.random.default_rng(i), with_obstacle=i < 3) for i in range(4)]


@pytest.fixture(scope="module")
def verified(tmp_path_factory: pytest.TempPathFactory, scene: Scene, setups: list[Setup]) -> Path:
    root = tmp_path_factory.mktemp("verify")
    model = root / "model.pt"
    save_tm(
        model,
        new_tm(TMConfig(n_timesteps=5, d_shared=8), VariantConfig(n_gru=1, d_gru=8)),
        scene=SceneConfig(),
    )
    rows = [_row(10 + i, x) for i, x in enumerate(setups)]
    rows.append(_row(99, *_inside_start(scene)))
    write_queries(root / "q.parquet", rows)
    plan_queries(model, root / "q.parquet", root / "plans.parquet", progress=False, verify=PlannerConfig())
    return root / "plans.parquet"


def test_verified_paths_are_clear_of_the_box(verified: Path, scene: Scene, setups: list[Setup]) -> None:
    table = read_plans(verified)
    assert table.schema.remove_metadata() == PLAN_SCHEMA
    meta = plan_metadata(verified)
    assert meta["verified"] and meta["schema_version"] == 2 and meta["checker"] == "tiered"
    df = table.to_pandas()
    for i, s in enumerate(setups):
        q = df[df.query_id == 10 + i]
        assert q.status.iloc[0].startswith("ok") and q.solved_by.iloc[0] in ("proposal", "repair", "rrt")
        path = np.stack(q.theta)
        assert np.allclose(path[0], s.theta0) and np.allclose(path[-1], s.theta_goal)
        assert q.waypoint.tolist() == list(range(len(q))) and q.mgt.iloc[-1] == 1.0
        scene.load_setup(s)
        assert not any(scene.penetrates(theta) for theta in densify(path, 0.01))


def test_start_inside_the_box_is_invalid_start(verified: Path) -> None:
    df = read_plans(verified).to_pandas()
    bad = df[df.query_id == 99]
    assert len(bad) == 1 and bad.status.iloc[0] == "invalid_start" and pd.isna(bad.solved_by.iloc[0])
    assert np.isnan(np.stack(bad.theta)).all()


def test_status_columns_are_validated(verified: Path, tmp_path: Path) -> None:
    table = pq.read_table(verified)
    status = table["status"].to_pylist()
    status[0] = "maybe"
    field = table.schema.field("status")
    bad = table.set_column(table.schema.get_field_index("status"), field, pa.array(status, pa.string()))
    pq.write_table(bad, tmp_path / "bad.parquet")
    with pytest.raises(ArtifactError, match="status 'maybe'"):
        read_plans(tmp_path / "bad.parquet")
    solved = table["solved_by"].to_pylist()
    solved[0] = None
    field = table.schema.field("solved_by")
    bad = table.set_column(table.schema.get_field_index("solved_by"), field, pa.array(solved, pa.string()))
    pq.write_table(bad, tmp_path / "bad2.parquet")
    with pytest.raises(ArtifactError, match="solved_by None"):
        read_plans(tmp_path / "bad2.parquet")


def test_cli_verify_flag(verified: Path, tmp_path: Path) -> None:
    meta = plan_metadata(verified)
    out = tmp_path / "cli.parquet"
    res = CliRunner().invoke(
        app,
        ["plan", "--model", meta["model"], "--queries", meta["queries"], "--out", str(out), "--verify",
         "--params", str(tmp_path / "none.yaml")],
    )  # fmt: skip
    assert res.exit_code == 0, res.output
    assert "(verified)" in res.output and plan_metadata(out)["verified"]
    assert read_plans(out).num_rows == pq.read_table(verified).num_rows
