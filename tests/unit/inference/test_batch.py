"""Batch planning: query file validation, plan_queries output, `neuroplan plan` / `neuroplan show`."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
import yaml
from procs import on_full_disk
from typer.testing import CliRunner

from neuroplan.artifacts import write_meta
from neuroplan.cli import app
from neuroplan.codec import STATE
from neuroplan.config import Params, SceneConfig, TMConfig, VariantConfig, to_dict
from neuroplan.data.schema import trajectories_table, write_part
from neuroplan.errors import ArtifactError, NeuroplanError
from neuroplan.inference.batch import PLAN_SCHEMA, plan_metadata, plan_queries
from neuroplan.inference.queries import (
    QUERY_SCHEMA,
    make_queries_from_dataset,
    queries_table,
    read_queries,
    write_queries,
)
from neuroplan.models.tm_inference import save_tm
from neuroplan.planner import query_states
from neuroplan.sim import Scene, sample_setup
from neuroplan.training.tm import new_tm

CFG = SceneConfig()
N_TIMESTEPS = 5


@pytest.fixture(scope="module")
def setups(scene: Scene) -> list:
    return [sample_setup(scene, np.random.default_rng(i), with_obstacle=i % 2 == 0) for i in range(4)]


@pytest.fixture(scope="module")
def rows(setups: list) -> list[dict]:
    """Queries 0/1 give theta_goal, 2/3 leave it to IK; 0/2 have an obstacle, 1/3 none."""
    return [
        {
            "query_id": 100 + i,
            "theta_start": s.theta0,
            "goal_xyz": s.goal_xyz,
            "goal_quat": s.goal_quat,
            "obstacle_xyz": s.obstacle_xyz,
            "obstacle_quat": s.obstacle_quat,
            "theta_goal": s.theta_goal if i < 2 else None,
        }
        for i, s in enumerate(setups)
    ]


@pytest.fixture(scope="module")
def model_path(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("tm") / "model.pt"
    save_tm(
        path,
        new_tm(TMConfig(n_timesteps=N_TIMESTEPS, d_shared=8), VariantConfig(n_gru=1, d_gru=8)),
        scene=SceneConfig(),
    )
    return path


@pytest.fixture(scope="module")
def query_path(tmp_path_factory: pytest.TempPathFactory, rows: list[dict]) -> Path:
    return write_queries(tmp_path_factory.mktemp("q") / "queries.parquet", rows)


def _check_plans(path: Path, rows: list[dict]) -> pd.DataFrame:
    table = pq.read_table(path)
    assert table.schema.remove_metadata() == PLAN_SCHEMA
    df = table.to_pandas()
    assert len(df) == len(rows) * N_TIMESTEPS
    assert df["query_id"].tolist() == [r["query_id"] for r in rows for _ in range(N_TIMESTEPS)]
    assert df["waypoint"].tolist() == list(range(N_TIMESTEPS)) * len(rows)
    theta, ef = np.stack(df["theta"]), np.stack(df["ef_xyz"])
    assert theta.shape == (len(df), 7) and ef.shape == (len(df), 3)
    assert np.all(np.isfinite(theta)) and np.all(np.isfinite(ef))
    assert np.all((df["mgt"] >= 0) & (df["mgt"] <= 1))
    meta = plan_metadata(path)
    assert meta["n_timesteps"] == N_TIMESTEPS and meta["n_queries"] == len(rows)
    assert meta["model_config"]["d_gru"] == 8
    return df


def test_plan_queries(model_path: Path, query_path: Path, rows: list[dict], tmp_path: Path) -> None:
    out = tmp_path / "plans.parquet"
    assert plan_queries(model_path, query_path, out, batch_size=3, progress=False) == 4
    df = _check_plans(out, rows)
    # An untrained TM proposes the evenly spaced start->goal joint line: waypoint 0 is near theta_start.
    first = np.stack(df[df["waypoint"] == 0]["theta"])
    np.testing.assert_allclose(first[0], rows[0]["theta_start"], atol=0.5)
    # Same inputs and batch size -> byte-identical output.
    again = tmp_path / "again.parquet"
    plan_queries(model_path, query_path, again, batch_size=3, progress=False)
    assert out.read_bytes() == again.read_bytes()
    # Another batch size changes the plans only within float32 rounding (GEMM blocking differs).
    out2 = tmp_path / "plans2.parquet"
    plan_queries(model_path, query_path, out2, batch_size=256, progress=False)
    df2 = pq.read_table(out2).to_pandas()
    for col in ("theta", "ef_xyz"):
        np.testing.assert_allclose(np.stack(df2[col]), np.stack(df[col]), rtol=0, atol=1e-5)
    np.testing.assert_allclose(df2["mgt"], df["mgt"], rtol=0, atol=1e-6)
    assert not list(tmp_path.glob("*.tmp"))


def test_query_states(scene: Scene, query_path: Path, setups: list) -> None:
    batch = read_queries(query_path, scene.lower, scene.upper)
    cols = (batch.theta_start, batch.goal_xyz, batch.goal_quat, batch.obstacle_xyz, batch.obstacle_quat)
    s0, sT, theta_goal = query_states(scene, *cols, batch.theta_goal, batch.where)
    for i, setup in enumerate(setups):
        scene.load_setup(setup)
        np.testing.assert_allclose(s0[i], scene.state(), atol=1e-9)
        np.testing.assert_allclose(sT[i], scene.goal_state(setup), atol=1e-9)
        # IK of a missing theta_goal is the sampler's own goal configuration.
        np.testing.assert_allclose(theta_goal[i], setup.theta_goal, atol=1e-9)
    assert np.all(sT[:, STATE["mgt"].start] == 1.0) and np.all(s0[:, STATE["mgt"].start] == 0.0)


def test_pandas_written_queries_are_accepted(model_path: Path, rows: list[dict], tmp_path: Path) -> None:
    """What docs/PLANNING.md shows: plain pandas lists (list<double>), None for no obstacle, no theta_goal."""
    df = pd.DataFrame(
        {
            "query_id": [r["query_id"] for r in rows],
            "theta_start": [r["theta_start"].tolist() for r in rows],
            "goal_xyz": [r["goal_xyz"].tolist() for r in rows],
            "goal_quat": [r["goal_quat"].tolist() for r in rows],
            "obstacle_xyz": [None] * len(rows),
            "obstacle_quat": [None] * len(rows),
        }
    )
    path = tmp_path / "q.parquet"
    df.to_parquet(path, index=False)
    plan_queries(model_path, path, tmp_path / "p.parquet", progress=False)
    _check_plans(tmp_path / "p.parquet", rows)


def test_empty_query_file(model_path: Path, rows: list[dict], tmp_path: Path) -> None:
    for name, write in (
        ("canonical", lambda p: write_queries(p, [])),
        (
            "pandas",
            lambda p: pd.DataFrame({k: pd.Series([], dtype=object) for k in rows[0]}).to_parquet(
                p, index=False
            ),
        ),
    ):
        path, out = tmp_path / f"{name}.parquet", tmp_path / f"{name}-plans.parquet"
        write(path)
        assert plan_queries(model_path, path, out, progress=False) == 0
        assert pq.read_table(out).num_rows == 0


def test_cli_plan_success(model_path: Path, query_path: Path, rows: list[dict], tmp_path: Path) -> None:
    out = tmp_path / "plans.parquet"
    args = ["plan", "--model", str(model_path), "--queries", str(query_path), "--out", str(out)]
    result = CliRunner().invoke(app, [*args, "--batch-size", "2"])
    assert result.exit_code == 0, result.output
    assert "planned 4 queries" in result.stdout
    _check_plans(out, rows)


def _mutate(rows: list[dict], i: int, **changes) -> list[dict]:
    out = [dict(r) for r in rows]
    out[i].update(changes)
    return out


def _write_table(path: Path, table: pa.Table) -> Path:
    pq.write_table(table, path)
    return path


def _write_text(path: Path, text: str) -> Path:
    path.write_text(text)
    return path


BAD_CASES = {
    "missing_column": (
        lambda rows, p: _write_table(p, queries_table(rows).drop_columns(["goal_quat"])),
        "goal_quat",
    ),
    "extra_column": (
        lambda rows, p: _write_table(p, queries_table(rows).append_column("speed", pa.array([1.0] * 4))),
        "speed",
    ),
    "wrong_type": (
        lambda rows, p: _write_table(
            p, queries_table(rows).set_column(1, "theta_start", pa.array([["a"] * 7] * 4))
        ),
        "theta_start",
    ),
    "wrong_list_size": (
        lambda rows, p: _write_table(
            p, queries_table(rows).set_column(3, "goal_quat", pa.array([[0.0, 0.0, 1.0]] * 4))
        ),
        "goal_quat",
    ),
    "bad_quaternion": (
        lambda rows, p: write_queries(p, _mutate(rows, 1, goal_quat=np.array([0, 0, 0.5, 0.5]))),
        "row 1",
    ),
    "nan": (
        lambda rows, p: write_queries(p, _mutate(rows, 2, goal_xyz=np.array([0.5, np.nan, 0.025]))),
        "NaN",
    ),
    "theta_out_of_limits": (
        lambda rows, p: write_queries(p, _mutate(rows, 3, theta_start=np.array([3.1, 0, 0, 0, 0, 0, 0.0]))),
        "joint limits",
    ),
    "obstacle_without_quat": (
        lambda rows, p: write_queries(p, _mutate(rows, 0, obstacle_quat=None)),
        "obstacle_quat",
    ),
    "duplicate_id": (lambda rows, p: write_queries(p, _mutate(rows, 1, query_id=100)), "query_id 100"),
    "ik_failure": (
        lambda rows, p: write_queries(p, _mutate(rows, 3, goal_xyz=np.array([2.5, 0.0, 0.025]))),
        "IK",
    ),
    "theta_goal_off_cube": (
        lambda rows, p: write_queries(p, _mutate(rows, 0, theta_goal=np.zeros(7))),
        "magnet_radius",
    ),
    "not_parquet": (lambda _rows, p: _write_text(p, "query_id,theta_start\n1,2\n"), "not a readable Parquet"),
    "missing_file": (lambda _rows, p: p, "not found"),
}


@pytest.mark.parametrize("case", sorted(BAD_CASES))
def test_cli_bad_queries(case: str, model_path: Path, rows: list[dict], tmp_path: Path) -> None:
    make, needle = BAD_CASES[case]
    path = make(rows, tmp_path / "q.parquet")
    out = tmp_path / "plans.parquet"
    result = CliRunner().invoke(
        app, ["plan", "--model", str(model_path), "--queries", str(path), "--out", str(out)]
    )
    assert result.exit_code == 1, result.output
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), result.stderr
    assert needle in lines[0] and str(path) in lines[0]
    assert "Traceback" not in result.output
    assert not out.exists()


def test_bad_batch_size_and_model(model_path: Path, query_path: Path, tmp_path: Path) -> None:
    with pytest.raises(NeuroplanError, match="batch size"):
        plan_queries(model_path, query_path, tmp_path / "p.parquet", batch_size=0)
    with pytest.raises(ArtifactError, match="checkpoint not found"):
        plan_queries(tmp_path / "nope.pt", query_path, tmp_path / "p.parquet")


def _tiny_dataset(scene: Scene, setups: list, path: Path) -> Path:
    rows = []
    for i, setup in enumerate(setups):
        s0, sT = scene.load_setup(setup), scene.goal_state(setup)
        rows.append(
            {
                "traj_id": i,
                "has_obstacle": setup.has_obstacle,
                "theta_goal": setup.theta_goal,
                "states": np.stack([s0, s0, sT]),
                "actions": np.zeros((2, 8)),
            }
        )
    write_part(path / "part-00000.parquet", trajectories_table(rows), {})
    write_meta(path, 1, "test", {"trajectories": len(rows)})
    return path


def test_queries_from_dataset_and_show(scene: Scene, setups: list, model_path: Path, tmp_path: Path) -> None:
    dataset = _tiny_dataset(scene, setups, tmp_path / "tm_test")
    qpath = tmp_path / "q.parquet"
    assert make_queries_from_dataset(dataset, qpath, n=3) == 3
    assert pq.read_table(qpath).schema.remove_metadata() == QUERY_SCHEMA
    batch = read_queries(qpath, scene.lower, scene.upper)
    assert batch.has_obstacle.tolist() == [True, False, True] and batch.has_theta_goal.all()
    assert plan_queries(model_path, qpath, tmp_path / "p.parquet", progress=False) == 3

    params = tmp_path / "params.yaml"
    # A full params file (every key listed, as `neuroplan profile default` writes it).
    params.write_text(yaml.safe_dump(to_dict(Params()), sort_keys=False))
    png = tmp_path / "x.png"
    result = CliRunner().invoke(
        app,
        [
            "show",
            "--model",
            str(model_path),
            "--dataset",
            str(dataset),
            "--out",
            str(png),
            "--n",
            "2",
            "--params",
            str(params),
        ],
    )
    assert result.exit_code == 0, result.output
    assert png.is_file() and png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def show_args(scene: Scene, setups: list, model_path: Path, tmp_path_factory: pytest.TempPathFactory) -> list:
    """``neuroplan show`` arguments, less ``--out``: a tiny dataset and a full params file."""
    root = tmp_path_factory.mktemp("show")
    dataset = _tiny_dataset(scene, setups, root / "tm_test")
    params = root / "params.yaml"
    params.write_text(yaml.safe_dump(to_dict(Params()), sort_keys=False))
    return [
        "show",
        "--model",
        str(model_path),
        "--dataset",
        str(dataset),
        "--n",
        "2",
        "--params",
        str(params),
    ]


def test_show_on_a_full_disk_is_one_line(show_args: list, tmp_path: Path, neuroplan_exe: str) -> None:
    full = tmp_path / "full"
    out, left = on_full_disk(full, [neuroplan_exe, *show_args, "--out", str(full / "x.png")], timeout=300)
    errors = [ln for ln in out.stderr.splitlines() if ln.strip() and not ln.startswith("pybullet build")]
    assert out.returncode == 1 and "Traceback" not in out.stderr, out.stderr[-3000:]
    assert len(errors) == 1 and "No space left on device" in errors[0] and "x.png" in errors[0], errors
    assert left == []
