"""A stage script given a corrupt input fails with one ``error:`` line and a non-zero exit (SPEC §9)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from procs import on_full_disk

from neuroplan.config import profile_params

ROOT = Path(__file__).resolve().parents[2]


def _stage(tmp_path: Path, script: str, *args: str) -> subprocess.CompletedProcess:
    env = {**os.environ, "MLFLOW_TRACKING_URI": f"sqlite:///{tmp_path / 'mlflow.db'}"}
    return subprocess.run(
        [sys.executable, str(ROOT / "stages" / script), "--params", str(ROOT / "params.yaml"), *args],
        cwd=tmp_path,
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )


def _one_error_line(out: subprocess.CompletedProcess) -> str:
    assert out.returncode == 1, (out.returncode, out.stderr[-3000:])
    assert "Traceback" not in out.stderr
    lines = [line for line in out.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("error:"), out.stderr[-3000:]
    return lines[0]


@pytest.fixture
def garbage_dataset(tmp_path: Path) -> Path:
    data = tmp_path / "d1"
    data.mkdir()
    (data / "part-00000.parquet").write_bytes(b"PAR1 this is not a parquet file")
    (data / "meta.json").write_text(json.dumps({"schema_version": 1, "params_hash": "x", "counts": {}}))
    return data


def test_train_model_on_corrupt_parquet(tmp_path: Path, garbage_dataset: Path) -> None:
    out = _stage(
        tmp_path,
        "train_model.py",
        "--kind", "fm",
        "--data", str(garbage_dataset),
        "--out", str(tmp_path / "fm"),
        "--metrics", str(tmp_path / "fm.json"),
        "--history", str(tmp_path / "fm.csv"),
    )  # fmt: skip
    line = _one_error_line(out)
    assert "part-00000.parquet" in line
    assert not (tmp_path / "fm" / "model.pt").exists()
    assert not (tmp_path / "fm.json").exists()


@pytest.mark.parametrize("head", ["contact", "distance"])
def test_head_training_on_corrupt_parquet(tmp_path: Path, garbage_dataset: Path, head: str) -> None:
    out = _stage(
        tmp_path,
        f"train_{head}.py",
        "--d3", str(garbage_dataset),
        "--out", str(tmp_path / head),
        "--metrics", str(tmp_path / f"{head}.json"),
    )  # fmt: skip
    assert "part-00000.parquet" in _one_error_line(out)
    assert not (tmp_path / head / "model.pt").exists()
    assert not (tmp_path / f"{head}.json").exists()


def test_stage_with_bad_params(tmp_path: Path, garbage_dataset: Path) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text("fm:\n  train:\n    lrr: 0.1\n")
    env = {**os.environ, "MLFLOW_TRACKING_URI": f"sqlite:///{tmp_path / 'mlflow.db'}"}
    out = subprocess.run(
        [sys.executable, str(ROOT / "stages" / "train_model.py"), "--params", str(bad), "--kind", "fm",
         "--data", str(garbage_dataset), "--out", str(tmp_path / "fm"), "--metrics", str(tmp_path / "m.json"),
         "--history", str(tmp_path / "h.csv")],
        cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert "fm.train.lrr" in _one_error_line(out)


@pytest.mark.parametrize("executor", ["local", "ray"])
def test_an_error_inside_a_shard_task_is_one_line_on_every_executor(tmp_path: Path, executor: str) -> None:
    # max_states 3: every expert run is too long, so shard 0 gives up after 100 attempts, inside
    # a worker (a Ray task, or this process for local with one worker).
    import yaml

    from neuroplan.config import profile_params

    data = profile_params(ROOT / "profiles", "tiny")
    data["data"] |= {"max_states": 3, "shard_trajectories": 1, "d3_trajectories": 2, "workers": 1}
    params = tmp_path / "params.yaml"
    params.write_text(yaml.safe_dump(data))
    env = {**os.environ, "MLFLOW_TRACKING_URI": f"sqlite:///{tmp_path / 'mlflow.db'}"}
    env["NEUROPLAN_EXECUTOR"] = executor
    if executor == "ray":
        # Ray's first start on a machine announces the auth token it creates, once, on stderr.
        warm = "import ray; ray.init(address='local', num_cpus=1, include_dashboard=False); ray.shutdown()"
        subprocess.run([sys.executable, "-c", warm], capture_output=True, timeout=120, check=True)
    out = subprocess.run(
        [sys.executable, str(ROOT / "stages" / "trajectories.py"), "--params", str(params),
         "--family", "midpoint", "--d3", str(tmp_path / "d3"), "--tm-test", str(tmp_path / "tm_test"),
         "--metrics", str(tmp_path / "m.json")],
        cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    # PyBullet's C code prints its build banner on import; that line is not ours.
    out.stderr = "\n".join(x for x in out.stderr.splitlines() if not x.startswith("pybullet build time"))
    line = _one_error_line(out)
    assert line == "error: trajectory shard 0: too many rejections {'too_long': 100}", line
    assert not (tmp_path / "d3" / "meta.json").exists()


def test_a_stage_on_a_full_disk_is_one_line(tmp_path: Path) -> None:
    """The transitions stage's first shard hits a full disk: one line, exit 1, nothing left there."""
    params = tmp_path / "params.yaml"
    tiny = profile_params(ROOT / "profiles", "tiny")
    tiny["tracking"]["enabled"] = False
    params.write_text(yaml.safe_dump(tiny, sort_keys=False))
    full = tmp_path / "full"
    outs = [f"--{name}={full / name}" for name in ("d1", "d2", "test")]
    cmd = [sys.executable, str(ROOT / "stages" / "transitions.py"), "--params", str(params), *outs]
    out, left = on_full_disk(full, [*cmd, f"--metrics={full / 'm.json'}"], cwd=tmp_path, timeout=300)
    out.stderr = "\n".join(ln for ln in out.stderr.splitlines() if not ln.startswith("pybullet build"))
    assert "No space left on device" in _one_error_line(out)
    # Finished shards may stay (a rerun resumes from them); no partial or temp file does.
    assert all(name.endswith(".parquet") and ".tmp" not in name for name in left), left
