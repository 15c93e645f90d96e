"""Bad command-line input fails early with one ``error:`` line and exit 1, losing nothing (issue 14
items 5 and 7): ``plan --out``, ``scene render/sample`` arguments, ``repro`` help and preflight."""

from __future__ import annotations

import os
import re
import socket
import subprocess
from pathlib import Path

import numpy as np
import pytest
import yaml
from procs import on_full_disk
from typer.testing import CliRunner

from neuroplan.cli import app
from neuroplan.config import SceneConfig, TMConfig, VariantConfig, profile_params
from neuroplan.inference.queries import write_queries
from neuroplan.models.tm_inference import save_tm
from neuroplan.pipeline.dvc_deps import pipeline_stages
from neuroplan.sim import sample_setup
from neuroplan.training.tm import new_tm

ROOT = Path(__file__).resolve().parents[2]


def _one_error_line(result) -> str:
    assert result.exit_code == 1, result.output
    assert "Traceback" not in result.output
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: "), result.stderr
    return lines[0]


@pytest.fixture(scope="module")
def model_path(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("tm") / "model.pt"
    save_tm(
        path,
        new_tm(TMConfig(n_timesteps=5, d_shared=8), VariantConfig(n_gru=1, d_gru=8)),
        scene=SceneConfig(),
    )
    return path


@pytest.fixture
def query_path(scene, tmp_path: Path) -> Path:
    rows = []
    for i in range(2):
        s = sample_setup(scene, np.random.default_rng(i), with_obstacle=i == 0)
        rows.append(
            {
                "query_id": i,
                "theta_start": s.theta0,
                "goal_xyz": s.goal_xyz,
                "goal_quat": s.goal_quat,
                "obstacle_xyz": s.obstacle_xyz,
                "obstacle_quat": s.obstacle_quat,
                "theta_goal": s.theta_goal,
            }
        )
    return write_queries(tmp_path / "queries.parquet", rows)


def _plan(model: Path, queries: Path, out: Path):
    return CliRunner().invoke(
        app, ["plan", "--model", str(model), "--queries", str(queries), "--out", str(out)]
    )


def test_plan_out_equal_to_queries_keeps_the_input(model_path: Path, query_path: Path) -> None:
    before = query_path.read_bytes()
    line = _one_error_line(_plan(model_path, query_path, query_path))
    assert "input file" in line
    assert query_path.read_bytes() == before


def test_plan_out_through_a_symlink_to_the_queries(model_path: Path, query_path: Path) -> None:
    link = query_path.with_name("alias.parquet")
    link.symlink_to(query_path)
    before = query_path.read_bytes()
    assert "input file" in _one_error_line(_plan(model_path, query_path, link))
    assert query_path.read_bytes() == before


@pytest.mark.parametrize("case", ["directory", "parent_is_file"])
def test_plan_bad_out_fails_before_planning(case: str, query_path: Path, tmp_path: Path) -> None:
    if case == "directory":
        out, needle = tmp_path, "is a directory"
    else:
        (tmp_path / "afile").write_text("x")
        out, needle = tmp_path / "afile" / "plans.parquet", "is a file"
    # The model does not exist: the --out error coming instead shows it is checked before any work.
    line = _one_error_line(_plan(tmp_path / "missing.pt", query_path, out))
    assert needle in line and "--out" in line


@pytest.mark.skipif(os.geteuid() == 0, reason="root may write anywhere")
def test_plan_unwritable_out_dir(model_path: Path, query_path: Path, tmp_path: Path) -> None:
    locked = tmp_path / "locked"
    locked.mkdir(mode=0o500)
    assert "not writable" in _one_error_line(_plan(model_path, query_path, locked / "p.parquet"))


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["render", "--width", "-5"], "--width -5"),
        (["render", "--width", "0"], "--width 0"),
        (["render", "--height", "0"], "--height 0"),
        (["render", "--seed", "-1"], "--seed -1"),
        (["sample", "--seed", "-1"], "--seed -1"),
    ],
)
def test_scene_bad_arguments(args: list[str], needle: str, tmp_path: Path, neuroplan_exe: str) -> None:
    # A subprocess: TinyRenderer's std::bad_alloc would abort the interpreter, not raise.
    cmd = [neuroplan_exe, "scene", *args, "--params", str(ROOT / "params.yaml")]
    if args[0] == "render":
        cmd += ["--out", str(tmp_path / "s.png")]
    out = subprocess.run(cmd, capture_output=True, text=True, timeout=120, cwd=tmp_path)
    assert out.returncode == 1, (out.returncode, out.stderr[-2000:])
    errors = [line for line in out.stderr.splitlines() if line.startswith("error:")]
    assert len(errors) == 1 and needle in errors[0], out.stderr
    assert "Traceback" not in out.stderr
    assert not (tmp_path / "s.png").exists()


def _stage_names() -> set[str]:
    """Every stage name ``dvc repro`` accepts: plain ones and ``<foreach>@<variant>``."""
    variants = yaml.safe_load((ROOT / "params.yaml").read_text())["variants"]
    names = set()
    for name, (_, spec) in pipeline_stages(ROOT).items():
        names |= {f"{name}@{v}" for v in variants} if "foreach" in spec else {name}
    return names


def test_repro_help_names_real_stages() -> None:
    result = CliRunner().invoke(app, ["repro", "--help"], terminal_width=200)
    assert result.exit_code == 0
    at_names = set(re.findall(r"\b\w+@\w+\b", result.output))
    assert at_names, result.output  # the help gives a foreach example
    assert at_names <= _stage_names(), at_names - _stage_names()


def test_repro_unreachable_store_fails_before_dvc(tmp_path: Path, neuroplan_exe: str) -> None:
    made = CliRunner().invoke(
        app,
        [
            "profile",
            "default",
            "--out",
            str(tmp_path / "params.yaml"),
            "--profiles-dir",
            str(ROOT / "profiles"),
        ],
    )
    assert made.exit_code == 0, made.output
    env = {**os.environ, "MLFLOW_TRACKING_URI": "http://127.0.0.1:9"}
    out = subprocess.run(
        [neuroplan_exe, "repro"],
        capture_output=True, text=True, timeout=120, cwd=tmp_path, env=env,
    )  # fmt: skip
    assert out.returncode == 1, out.stderr
    lines = [line for line in out.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and "unreachable" in lines[0] and "tracking.enabled: false" in lines[0]
    assert "dvc" not in out.stdout.lower()  # DVC never started


def test_repro_dead_ray_address_fails_before_dvc(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Ray's client retries a dead RAY_ADDRESS for minutes, deaf to Ctrl-C: refused before DVC runs."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        address = f"127.0.0.1:{s.getsockname()[1]}"  # released below: nothing listens there
    monkeypatch.chdir(tmp_path)  # no DVC project here: had DVC started, its own error would show
    monkeypatch.setenv("RAY_ADDRESS", address)
    line = _one_error_line(CliRunner().invoke(app, ["repro", "--executor", "ray"]))
    assert f"RAY_ADDRESS {address}: no Ray cluster answers" in line


def test_profile_tiny_says_it_will_rewrite_reports(tmp_path: Path) -> None:
    out = tmp_path / "params.yaml"
    result = CliRunner().invoke(
        app, ["profile", "tiny", "--out", str(out), "--profiles-dir", str(ROOT / "profiles")]
    )
    assert result.exit_code == 0, result.output
    assert "reports/" in result.stderr and "neuroplan profile default --restore" in result.stderr
    quiet = CliRunner().invoke(
        app, ["profile", "default", "--out", str(out), "--profiles-dir", str(ROOT / "profiles")]
    )
    assert quiet.exit_code == 0 and "reports/" not in quiet.stderr


def _full_disk_error(out: subprocess.CompletedProcess, left: list[str]) -> str:
    """One ``error:`` line naming the full disk, exit 1, and nothing (partial or temp) left on it."""
    assert out.returncode == 1, (out.returncode, out.stderr[-3000:])
    assert "Traceback" not in out.stderr and left == [], (left, out.stderr[-3000:])
    lines = [ln for ln in out.stderr.splitlines() if ln.strip() and not ln.startswith("pybullet build")]
    assert len(lines) == 1 and lines[0].startswith("error: "), out.stderr[-3000:]
    assert "No space left on device" in lines[0], lines[0]
    return lines[0]


@pytest.mark.parametrize("command", ["plan", "render"])
def test_a_full_disk_is_one_line_and_leaves_nothing(
    command: str, model_path: Path, query_path: Path, tmp_path: Path, neuroplan_exe: str
) -> None:
    full = tmp_path / "full"
    if command == "plan":
        args = ["plan", "--model", str(model_path), "--queries", str(query_path)]
        name = "p.parquet"
    else:
        args = ["scene", "render", "--width", "64", "--height", "48", "--params", str(ROOT / "params.yaml")]
        name = "s.png"
    out, left = on_full_disk(
        full, [neuroplan_exe, *args, "--out", str(full / name)], timeout=300, cwd=tmp_path
    )
    assert name in _full_disk_error(out, left)


@pytest.fixture
def ablate_args(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> list[str]:
    """``neuroplan ablate`` in an empty folder: a full params file (tracking off), one setting."""
    monkeypatch.chdir(tmp_path)  # no data/ here: a command that starts the work fails on it
    params = profile_params(ROOT / "profiles", "default")
    params["tracking"]["enabled"] = False
    (tmp_path / "params.yaml").write_text(yaml.safe_dump(params, sort_keys=False))
    (tmp_path / "ablations.yaml").write_text("settings:\n  plain: {variant: TM5}\n")
    return ["ablate", "--params", "params.yaml", "--settings", "ablations.yaml"]


def test_ablate_unwritable_out_fails_before_training(ablate_args: list[str], tmp_path: Path) -> None:
    (tmp_path / "afile").write_text("x")
    line = _one_error_line(CliRunner().invoke(app, [*ablate_args, "--out", "afile"]))
    assert "--out afile" in line  # not the missing D3 that training would have hit first


def test_ablate_reads_the_d3_it_is_given(ablate_args: list[str]) -> None:
    line = _one_error_line(CliRunner().invoke(app, [*ablate_args, "--out", "res", "--d3", "elsewhere/d3"]))
    assert "elsewhere/d3" in line, line  # the given D3 is read (missing here), not data/trajectories/d3


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["show", "--out", "."], "--out .: is a directory"),
        (["show", "--out", "x.png", "--n", "0"], "--n 0: must be >= 1"),
        (["profile", "default", "--out", "."], "--out .: is a directory"),
    ],
)
def test_show_and_profile_check_their_options_first(
    args: list[str], needle: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(tmp_path)
    missing = ["--model", "missing.pt", "--params", "missing.yaml"] if args[0] == "show" else []
    # The model, params and profiles are all missing: the option's error coming instead shows that
    # it is checked before any work.
    line = _one_error_line(CliRunner().invoke(app, [*args, *missing]))
    assert needle in line, line


def _git(repo: Path, *args: str) -> str:
    return subprocess.run(["git", *args], cwd=repo, capture_output=True, text=True, check=True).stdout


def test_profile_default_restore_brings_back_the_committed_results(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """After a tiny-profile repro (reports rewritten, the lock files staged by DVC) one command goes
    back; the printed `git checkout reports` left dvc.lock staged."""
    _git(tmp_path, "init", "-q")
    sub_lock = "pipelines/tm_rectify/dvc.lock"
    for d in ("reports", "pipelines/tm_rectify"):
        (tmp_path / d).mkdir(parents=True)
    committed = {"reports/README.md": "default results\n", "dvc.lock": "schema: '2.0'\n", sub_lock: "s\n"}
    for name, text in committed.items():
        (tmp_path / name).write_text(text)
    _git(tmp_path, "add", ".")
    _git(tmp_path, "-c", "user.name=t", "-c", "user.email=t@t", "commit", "-qm", "default")
    (tmp_path / "reports/README.md").write_text("tiny results\n")
    (tmp_path / "dvc.lock").write_text("tiny lock\n")
    (tmp_path / sub_lock).write_text("tiny sub lock\n")
    _git(tmp_path, "add", "dvc.lock", sub_lock)  # DVC's autostage
    monkeypatch.chdir(tmp_path)
    args = ["profile", "default", "--restore", "--profiles-dir", str(ROOT / "profiles")]
    result = CliRunner().invoke(app, args)
    assert result.exit_code == 0, result.output
    assert (tmp_path / "reports/README.md").read_text() == "default results\n"
    assert (tmp_path / "dvc.lock").read_text() == "schema: '2.0'\n"
    assert (tmp_path / sub_lock).read_text() == "s\n"
    assert _git(tmp_path, "status", "--porcelain") == "?? params.yaml\n"  # nothing else changed or staged
    assert (tmp_path / "params.yaml").is_file()
    refused = CliRunner().invoke(
        app, ["profile", "tiny", "--restore", "--profiles-dir", str(ROOT / "profiles")]
    )
    assert "only with the default profile" in _one_error_line(refused)
