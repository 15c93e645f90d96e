"""The ``neuroplan`` command line: help, scene sample/render, inspect errors."""

from __future__ import annotations

import re
import struct
import subprocess
from pathlib import Path

import pytest
from typer.testing import CliRunner

from neuroplan.cli import app
from neuroplan.codec import STATE_HEADS

COMMANDS = ("profile", "check", "repro", "inspect", "plan", "show", "scene")


def _run(exe: str, *args: str, cwd: Path | None = None) -> subprocess.CompletedProcess:
    return subprocess.run([exe, *args], capture_output=True, text=True, timeout=120, cwd=cwd)


def test_help_lists_commands(neuroplan_exe: str) -> None:
    out = _run(neuroplan_exe, "--help")
    assert out.returncode == 0, out.stderr
    for name in COMMANDS:
        assert re.search(rf"\b{name}\b", out.stdout), name


def test_scene_help_lists_subcommands() -> None:
    result = CliRunner().invoke(app, ["scene", "--help"])
    assert result.exit_code == 0
    assert "sample" in result.output and "render" in result.output


def _state_values(stdout: str) -> dict[str, list[float]]:
    """Parse the ``state s_0:`` block: ``  <head> [<unit>] [v v v]`` per head."""
    block = stdout.split("state s_0:", 1)[1]
    out = {}
    for line in block.strip().splitlines():
        m = re.match(r"\s*(\w+)\s+\[[^\]]*\]\s+\[([^\]]*)\]", line)
        assert m, line
        out[m.group(1)] = [float(v) for v in m.group(2).split()]
    return out


def test_scene_sample_prints_setup_and_state(neuroplan_exe: str, project_root: Path) -> None:
    params = str(project_root / "params.yaml")
    first = _run(neuroplan_exe, "scene", "sample", "--seed", "3", "--params", params)
    assert first.returncode == 0, first.stderr
    assert "setup (seed 3)" in first.stdout
    for name in ("theta0", "theta_goal", "goal_xyz", "goal_quat", "obstacle_xyz", "obstacle_quat"):
        assert name in first.stdout
    state = _state_values(first.stdout)
    assert list(state) == [h.name for h in STATE_HEADS]
    assert [len(v) for v in state.values()] == [h.size for h in STATE_HEADS]
    assert sum(len(v) for v in state.values()) == 29
    assert state["o_xyz"] != [-2.0, -2.0, -2.0]
    again = _run(neuroplan_exe, "scene", "sample", "--seed", "3", "--params", params)
    assert again.stdout == first.stdout
    other = _run(neuroplan_exe, "scene", "sample", "--seed", "4", "--params", params)
    assert _state_values(other.stdout) != state


def test_scene_sample_no_obstacle_uses_sentinel(project_root: Path) -> None:
    result = CliRunner().invoke(
        app,
        ["scene", "sample", "--seed", "1", "--no-obstacle", "--params", str(project_root / "params.yaml")],
    )
    assert result.exit_code == 0, result.output
    state = _state_values(result.stdout)
    assert state["o_xyz"] == [-2.0] * 3 and state["o_R"] == [-2.0] * 4


def test_scene_render_writes_png(tmp_path: Path, project_root: Path) -> None:
    out = tmp_path / "x.png"
    result = CliRunner().invoke(
        app,
        ["scene", "render", "--seed", "1", "--out", str(out), "--width", "160", "--height", "120",
         "--params", str(project_root / "params.yaml")],
    )  # fmt: skip
    assert result.exit_code == 0, result.output
    data = out.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    width, height = struct.unpack(">II", data[16:24])  # IHDR
    assert (width, height) == (160, 120)


@pytest.mark.parametrize(
    "args", [["inspect", "{tmp}/missing"], ["scene", "sample", "--params", "{tmp}/none.yaml"]]
)
def test_user_errors_are_one_line_exit_1(tmp_path: Path, args: list[str]) -> None:
    result = CliRunner().invoke(app, [a.format(tmp=tmp_path) for a in args])
    assert result.exit_code == 1
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error:"), result.stderr
    assert "Traceback" not in result.output


def test_inspect_missing_path_subprocess(neuroplan_exe: str, tmp_path: Path) -> None:
    out = _run(neuroplan_exe, "inspect", str(tmp_path / "nope"))
    assert out.returncode == 1
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error:") and "nope" in lines[0]


def test_inspect_corrupt_parquet_one_line(tmp_path: Path) -> None:
    (tmp_path / "part-00000.parquet").write_bytes(b"not parquet at all")
    result = CliRunner().invoke(app, ["inspect", str(tmp_path)])
    assert result.exit_code == 1
    assert len(result.stderr.strip().splitlines()) == 1
