"""The ``neuroplan`` command line (typer). Heavy imports live inside the commands so that
``neuroplan --help`` is instant."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import typer

app = typer.Typer(
    add_completion=False, no_args_is_help=True, help="Self-supervised neural trajectory planning."
)
scene_app = typer.Typer(no_args_is_help=True, help="Look at the simulated scene.")
app.add_typer(scene_app, name="scene")

PARAMS = typer.Option(
    Path("params.yaml"), "--params", help="params file (a profile written by `neuroplan profile`)"
)


def _fail(exc: Exception) -> None:
    typer.echo(f"error: {exc}", err=True)
    raise typer.Exit(1)


def _guard(fn):
    """Run ``fn``; user errors become one line on stderr and exit status 1."""
    from neuroplan.errors import NeuroplanError

    try:
        return fn()
    except NeuroplanError as exc:
        _fail(exc)


@app.command()
def profile(
    name: str = typer.Argument(..., help="default | tiny | paper (files in profiles/)"),
    out: Path = typer.Option(Path("params.yaml"), "--out", help="params file to write"),
    profiles_dir: Path = typer.Option(Path("profiles"), "--profiles-dir"),
) -> None:
    """Write the params of a profile (defaults + profiles/NAME.yaml) to params.yaml."""
    import yaml

    from neuroplan.artifacts import write_text
    from neuroplan.config import profile_params

    def run() -> None:
        data = profile_params(profiles_dir, name)
        header = f"# neuroplan params, profile '{name}' (written by `neuroplan profile {name}`)\n"
        write_text(out, header + yaml.safe_dump(data, sort_keys=False))
        typer.echo(f"wrote {out} (profile {name})")

    _guard(run)


@app.command()
def check(params: Path = PARAMS) -> None:
    """Validate a params file; prints the first problem as one line."""
    from neuroplan.config import load_params

    _guard(lambda: load_params(params))
    typer.echo(f"{params}: ok")


@app.command()
def repro(
    stage: str = typer.Argument(
        None, help="a dvc.yaml stage (e.g. transitions, train_fm, evaluate@TM1); all if omitted"
    ),
) -> None:
    """Run pipeline stages through DVC (`dvc repro [STAGE]`), so caching and locks stay consistent."""
    import os

    cmd = [sys.executable, "-m", "dvc", "repro", *([stage] if stage else [])]
    # dvc.yaml's stage commands call `python`: make it this interpreter.
    env = {**os.environ, "PATH": f"{Path(sys.executable).parent}{os.pathsep}{os.environ.get('PATH', '')}"}
    raise typer.Exit(subprocess.call(cmd, env=env))


@scene_app.command("sample")
def scene_sample(
    seed: int = typer.Option(0, "--seed"),
    obstacle: bool = typer.Option(True, "--obstacle/--no-obstacle"),
    params: Path = PARAMS,
) -> None:
    """Sample a setup and print it with its state vector."""
    import numpy as np

    from neuroplan.codec import STATE_HEADS
    from neuroplan.config import load_params
    from neuroplan.sim import Scene, sample_setup

    def run() -> None:
        p = load_params(params)
        with Scene(p.scene) as scene:
            setup = sample_setup(scene, np.random.default_rng(seed), with_obstacle=obstacle)
            s = scene.load_setup(setup)
        np.set_printoptions(precision=4, suppress=True)
        typer.echo(f"setup (seed {seed}):")
        for name in ("theta0", "theta_goal", "goal_xyz", "goal_quat", "obstacle_xyz", "obstacle_quat"):
            typer.echo(f"  {name:14s} {getattr(setup, name)}")
        typer.echo("state s_0:")
        for h in STATE_HEADS:
            typer.echo(f"  {h.name:7s} [{h.unit}] {s[h.slice]}")

    _guard(run)


@scene_app.command("render")
def scene_render(
    seed: int = typer.Option(0, "--seed"),
    out: Path = typer.Option(Path("scene.png"), "--out"),
    obstacle: bool = typer.Option(True, "--obstacle/--no-obstacle"),
    width: int = typer.Option(800, "--width"),
    height: int = typer.Option(600, "--height"),
    params: Path = PARAMS,
) -> None:
    """Render a sampled setup offscreen (TinyRenderer) to a PNG."""
    import numpy as np

    from neuroplan.config import load_params
    from neuroplan.reporting.images import save_png
    from neuroplan.sim import Scene, sample_setup

    def run() -> None:
        p = load_params(params)
        with Scene(p.scene) as scene:
            scene.load_setup(sample_setup(scene, np.random.default_rng(seed), with_obstacle=obstacle))
            save_png(out, scene.render(width, height))
        typer.echo(f"wrote {out}")

    _guard(run)


@app.command()
def inspect(
    path: Path = typer.Argument(
        ..., help="a dataset folder (data/transitions/d1, data/trajectories/d3, ...)"
    ),
) -> None:
    """Summarise a dataset: counts per category, ratios, length histogram."""
    from neuroplan.data.summary import summarise

    _guard(lambda: typer.echo(summarise(path)))


@app.command()
def plan(
    model: Path = typer.Option(
        ..., "--model", help="trajectory-model checkpoint (data/tm/<V>/final/model.pt)"
    ),
    queries: Path = typer.Option(..., "--queries", help="query Parquet (see docs/PLANNING.md)"),
    out: Path = typer.Option(..., "--out", help="output Parquet of planned trajectories"),
    batch_size: int = typer.Option(256, "--batch-size"),
    params: Path = PARAMS,
) -> None:
    """Plan trajectories for a batch of queries (start theta, goal pose, obstacle pose or none)."""
    from neuroplan.config import load_params
    from neuroplan.planning.batch import plan_queries

    def run() -> None:
        scene = load_params(params).scene if params.is_file() else None
        n = plan_queries(model, queries, out, batch_size, scene_cfg=scene)
        typer.echo(f"planned {n} queries -> {out}")

    _guard(run)


@app.command()
def show(
    model: Path = typer.Option(..., "--model", help="trajectory-model checkpoint"),
    dataset: Path = typer.Option(Path("data/trajectories/tm_test"), "--dataset"),
    out: Path = typer.Option(Path("trajectories.png"), "--out"),
    n: int = typer.Option(8, "--n", help="trajectories per panel"),
    params: Path = PARAMS,
) -> None:
    """3D figure of a model's planned end-effector paths on test setups (obstacle / none)."""
    from neuroplan.config import load_params
    from neuroplan.pipeline.eval_stages import figure_for_model

    def run() -> None:
        p = load_params(params)
        figure_for_model(model, dataset, p.scene, out, n)
        typer.echo(f"wrote {out}")

    _guard(run)
