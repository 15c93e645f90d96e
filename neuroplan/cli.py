"""The ``neuroplan`` command line (typer). Heavy imports live inside the commands so that
``neuroplan --help`` is instant."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import typer

app = typer.Typer(
    add_completion=False, no_args_is_help=True, help="Self-supervised neural trajectory planning."
)
scene_app = typer.Typer(no_args_is_help=True, help="Look at the simulated scene.")
app.add_typer(scene_app, name="scene")

MAX_IMAGE_SIDE = 8192  # pixels; larger renders exhaust memory in TinyRenderer
PARAMS = typer.Option(
    Path("params.yaml"), "--params", help="params file (a profile written by `neuroplan profile`)"
)


def _fail(exc: Exception) -> None:
    typer.echo(f"error: {exc}", err=True)
    raise typer.Exit(1)


def _check_output_path(out: Path, *inputs: Path) -> None:
    """Refuse an output path that cannot be written, or that is one of the inputs, before any work.

    Checked up front so that a bad ``--out`` fails in a second instead of after all the planning,
    and never overwrites the query file it was given.
    """
    from neuroplan.errors import NeuroplanError

    out = Path(out)
    for given in inputs:
        if given.exists() and out.exists() and out.resolve() == Path(given).resolve():
            raise NeuroplanError(f"--out {out}: is the input file {given}; choose another output path")
    if out.is_dir():
        raise NeuroplanError(f"--out {out}: is a directory; give a file path (e.g. {out / 'plans.parquet'})")
    parent = out.parent
    while not parent.exists() and parent != parent.parent:
        parent = parent.parent  # the first existing ancestor: the one that must be a writable folder
    if not parent.is_dir():
        raise NeuroplanError(f"--out {out}: {parent} is a file, not a directory")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise NeuroplanError(f"--out {out}: directory {parent} is not writable")
    if out.exists() and not os.access(out, os.W_OK):
        raise NeuroplanError(f"--out {out}: file exists and is not writable")


def _check_output_dir(out: Path) -> None:
    """Refuse an output folder that cannot be written, before any work: made, then a file tried in it
    (the permission bits say "writable" to root on a read-only mount)."""
    import tempfile

    from neuroplan.errors import NeuroplanError

    out = Path(out)
    try:
        out.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=out):
            pass
    except FileExistsError:
        raise NeuroplanError(f"--out {out}: is a file; give a folder") from None
    except OSError as exc:
        raise NeuroplanError(
            f"--out {out}: cannot write there ({exc.strerror or type(exc).__name__})"
        ) from None


def _check_range(name: str, value: int, lo: int, hi: int | None = None) -> None:
    """One-line error for an integer option outside ``[lo, hi]``."""
    from neuroplan.errors import ConfigError

    if value < lo or (hi is not None and value > hi):
        bound = f"between {lo} and {hi}" if hi is not None else f">= {lo}"
        raise ConfigError(f"{name} {value}: must be {bound}")


def _guard(fn):
    """Run ``fn``; user errors and a full or read-only disk become one line on stderr and exit 1."""
    from neuroplan.artifacts import disk_error, disk_message
    from neuroplan.errors import NeuroplanError

    try:
        return fn()
    except NeuroplanError as exc:
        _fail(exc)
    except OSError as exc:
        if not disk_error(exc):
            raise
        _fail(OSError(disk_message(exc)))


# What a non-default profile's `dvc repro` rewrites among the committed files (DVC stages the lock
# files), as git pathspecs: the reports and every pipeline file's lock (neuroplan.pipeline.dvc_deps).
COMMITTED_RESULTS = ("reports", "dvc.lock", "pipelines/*/dvc.lock")


def _restore_committed() -> None:
    """``git restore`` the default profile's committed results from HEAD, index included."""
    from neuroplan.errors import NeuroplanError

    cmd = ["git", "restore", "--source=HEAD", "--staged", "--worktree", "--", *COMMITTED_RESULTS]
    try:
        out = subprocess.run(cmd, capture_output=True, text=True, timeout=120, check=False)
    except (OSError, subprocess.TimeoutExpired) as exc:
        raise NeuroplanError(f"--restore: cannot run git ({type(exc).__name__})") from None
    if out.returncode != 0:
        first = (out.stderr.strip().splitlines() or ["failed"])[0]
        raise NeuroplanError(f"--restore: {' '.join(cmd[:2])} {' '.join(COMMITTED_RESULTS)}: {first}")


@app.command()
def profile(
    name: str = typer.Argument(..., help="default | tiny | paper (files in profiles/)"),
    out: Path = typer.Option(Path("params.yaml"), "--out", help="params file to write"),
    profiles_dir: Path = typer.Option(Path("profiles"), "--profiles-dir"),
    restore: bool = typer.Option(
        False,
        "--restore",
        help="with `default`: also restore reports/ and the dvc.lock files from git HEAD (staged too)",
    ),
    variants: Path = typer.Option(
        None,
        "--variants",
        help="your variants, merged over the profile's (default: variants.yaml if present)",
    ),
) -> None:
    """Write the params of a profile (defaults + profiles/NAME.yaml + variants.yaml) to params.yaml."""
    import yaml

    from neuroplan.artifacts import write_text
    from neuroplan.config import USER_VARIANTS, profile_params
    from neuroplan.errors import ConfigError

    def run() -> None:
        if restore and name != "default":
            raise ConfigError(
                f"--restore: only with the default profile (its results are the committed ones), not {name!r}"
            )
        if variants is not None and not variants.is_file():
            raise ConfigError(f"--variants {variants}: file not found")
        _check_output_path(out)
        user = variants if variants is not None else Path(USER_VARIANTS)
        data = profile_params(profiles_dir, name, user if user.is_file() else None)
        if restore:
            _restore_committed()
        header = f"# neuroplan params, profile '{name}' (written by `neuroplan profile {name}`)\n"
        write_text(out, header + yaml.safe_dump(data, sort_keys=False))
        typer.echo(f"wrote {out} (profile {name})")
        if restore:
            restored = ", ".join(COMMITTED_RESULTS)
            typer.echo(
                f"restored {restored} from git HEAD (index too); "
                "`dvc checkout` brings back the default profile's data from the DVC cache"
            )
        if name != "default":
            typer.echo(
                f"note: `dvc repro` now rewrites reports/ and the dvc.lock files (committed from the "
                f"default profile; DVC stages them) with {name}-profile results; "
                "`neuroplan profile default --restore` undoes it",
                err=True,
            )

    _guard(run)


@app.command()
def check(params: Path = PARAMS) -> None:
    """Validate a params file; prints the first problem as one line."""
    from neuroplan.config import load_params

    _guard(lambda: load_params(params))
    typer.echo(f"{params}: ok")


@app.command()
def deps(
    write: bool = typer.Option(False, "--write", help="rewrite the stages' code deps from the imports"),
    check_only: bool = typer.Option(False, "--check", help="exit 1 if a stage's code deps differ"),
    project: Path = typer.Option(Path("."), "--project", help="folder holding dvc.yaml"),
) -> None:
    """Each stage's code deps from its script's import closure (files; logging and executors left out)."""
    from neuroplan.errors import ConfigError
    from neuroplan.pipeline.dvc_deps import stage_deps, write_deps

    def run() -> None:
        if write == check_only:
            raise ConfigError("give exactly one of --check and --write")
        if write:
            changed = write_deps(project)
            typer.echo(f"dvc.yaml, pipelines/: rewrote the code deps of {len(changed)} stage(s)")
            return
        wrong = [s for s in stage_deps(project) if s.missing or s.extra]
        for s in wrong:
            typer.echo(s.message() + " (fix: neuroplan deps --write)", err=True)
        if wrong:
            raise typer.Exit(1)
        typer.echo("dvc.yaml, pipelines/: every stage's code deps match its imports")

    _guard(run)


@app.command()
def repro(
    stage: str = typer.Argument(
        None, help="a pipeline stage by name (e.g. transitions, train_fm, evaluate_tm@TM1); all if omitted"
    ),
    params: Path = PARAMS,
    executor: str = typer.Option(
        "local",
        "--executor",
        help="local | ray: where shards and simulator episodes run (RAY_ADDRESS: a cluster)",
    ),
) -> None:
    """Run pipeline stages through DVC (`dvc repro [STAGE]`), so caching and locks stay consistent.

    The tracking store and, with ``--executor ray``, ``RAY_ADDRESS`` are checked first (seconds): an
    unreachable MLflow server or Ray cluster fails here, before DVC removes any stage's outputs.
    The executor reaches the stages as ``NEUROPLAN_EXECUTOR``; it is not a param, as it changes
    where the work runs and never what it gives.
    """
    from neuroplan.config import load_params
    from neuroplan.executor import EXECUTORS, check_ray_address
    from neuroplan.pipeline.dvc_deps import stage_target
    from neuroplan.pipeline.entry import EXECUTOR_ENV
    from neuroplan.tracking import check_store

    def preflight() -> None:
        if executor == "ray" and os.environ.get("RAY_ADDRESS"):
            check_ray_address(os.environ["RAY_ADDRESS"])
        if params.is_file():
            p = load_params(params)
            check_store(p.tracking, os.environ.get("MLFLOW_TRACKING_URI"), Path.cwd())

    if executor not in EXECUTORS:
        _fail(ValueError(f"--executor {executor!r}: not one of {', '.join(EXECUTORS)}"))
    # A bare stage name of a pipelines/<s>/dvc.yaml file becomes DVC's file-qualified target.
    target = [_guard(lambda: stage_target(Path.cwd(), stage))] if stage else []
    _guard(preflight)
    cmd = [sys.executable, "-m", "dvc", "repro", *target]
    # dvc.yaml's stage commands call `python`: make it this interpreter.
    path = f"{Path(sys.executable).parent}{os.pathsep}{os.environ.get('PATH', '')}"
    env = {**os.environ, "PATH": path, EXECUTOR_ENV: executor}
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
        _check_range("--seed", seed, 0)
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
        _check_range("--seed", seed, 0)
        # TinyRenderer aborts the process (std::bad_alloc) on a negative size: check here.
        _check_range("--width", width, 1, MAX_IMAGE_SIDE)
        _check_range("--height", height, 1, MAX_IMAGE_SIDE)
        _check_output_path(out)
        p = load_params(params)
        with Scene(p.scene) as scene:
            scene.load_setup(sample_setup(scene, np.random.default_rng(seed), with_obstacle=obstacle))
            save_png(out, scene.render(width, height))
        typer.echo(f"wrote {out}")

    _guard(run)


@app.command()
def inspect(
    path: Path = typer.Argument(..., help="a dataset folder (data/transitions/d1, data/d3/midpoint, ...)"),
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
    verify: bool = typer.Option(
        False, "--verify", help="check and repair each plan (verified hybrid planner): never a colliding path"
    ),
    params: Path = PARAMS,
) -> None:
    """Plan trajectories for a batch of queries (start theta, goal pose, obstacle pose or none)."""
    from neuroplan.config import PlannerConfig, load_params
    from neuroplan.inference.batch import plan_queries

    def run() -> None:
        _check_output_path(out, queries, model)
        p = load_params(params) if params.is_file() else None
        scene = p.scene if p is not None else None
        planner = (p.planner if p is not None else PlannerConfig()) if verify else None
        budget = p.eval.hybrid_budget if p is not None else 1.0
        n = plan_queries(model, queries, out, batch_size, scene_cfg=scene, verify=planner, budget=budget)
        typer.echo(f"planned {n} queries{' (verified)' if verify else ''} -> {out}")

    _guard(run)


@app.command()
def show(
    model: Path = typer.Option(..., "--model", help="trajectory-model checkpoint"),
    dataset: Path = typer.Option(Path("data/tm_test/midpoint"), "--dataset"),
    out: Path = typer.Option(Path("trajectories.png"), "--out"),
    n: int = typer.Option(8, "--n", help="trajectories per panel"),
    params: Path = PARAMS,
) -> None:
    """3D figure of a model's planned end-effector paths on test setups (obstacle / none)."""
    from neuroplan.config import load_params
    from neuroplan.pipeline.eval_stages import figure_for_model

    def run() -> None:
        _check_range("--n", n, 1)
        _check_output_path(out, model)
        p = load_params(params)
        figure_for_model(model, dataset, p.scene, out, n)
        typer.echo(f"wrote {out}")

    _guard(run)


@app.command("train-distance")
def train_distance_cmd(
    d3: Path = typer.Option(..., "--d3", help="a D3 folder (one family's), e.g. data/d3/anywhere"),
    out: Path = typer.Option(Path("data/models/distance"), "--out", help="folder for model.pt"),
    cost: str = typer.Option("soft", "--cost", help="collision cost it gives a TM: soft or hinge"),
    params: Path = PARAMS,
) -> None:
    """Fit a distance head on D3's queries (ablations: `contact_model: distance`, `distance_hinge`)."""
    from neuroplan.artifacts import write_json
    from neuroplan.config import load_params
    from neuroplan.errors import ConfigError
    from neuroplan.models.distance import COSTS
    from neuroplan.pipeline.distance_head import fit_distance

    def run() -> None:
        if cost not in COSTS:
            raise ConfigError(f"--cost {cost!r}: use one of {', '.join(COSTS)}")
        p = load_params(params)
        _check_output_dir(out)
        r = fit_distance(p.scene, p.data.seed, d3, out, cost=cost)
        write_json(out / "summary.json", {"d3": str(d3), **r})
        typer.echo(f"wrote {out}: validation MAE {1000 * r['val_mae_m']:.1f} mm "
                   f"({1000 * r['val_mae_near_m']:.1f} mm within 5 cm of the box)")  # fmt: skip

    _guard(run)


@app.command()
def ablate(
    names: list[str] = typer.Argument(None, help="settings to run (all if omitted)"),
    settings: Path = typer.Option(Path("ablations.yaml"), "--settings", help="the ablations file"),
    params: Path = PARAMS,
    out: Path = typer.Option(Path("reports/metrics/ablations"), "--out", help="one JSON per setting"),
    skip_done: bool = typer.Option(False, "--skip-done", help="keep settings whose JSON exists"),
    device: str = typer.Option(None, "--device", help="torch device (default: CUDA if available)"),
    d3: Path = typer.Option(Path("data/d3"), "--d3", help="the pipeline's D3 sets, one folder per family"),
    tm_test: Path = typer.Option(
        Path("data/tm_test"), "--tm-test", help="the pipeline's TM test sets, per family"
    ),
    models: Path = typer.Option(Path("data/models"), "--models", help="folder holding fm/ and im/"),
) -> None:
    """Train and evaluate ablation settings (docs/EXPERIMENTS.md); the report tabulates the results."""
    from neuroplan.config import load_params, params_hash, read_yaml
    from neuroplan.errors import ConfigError
    from neuroplan.pipeline.ablation import data_sources, ensure_data, load_ablations
    from neuroplan.pipeline.ablation_run import run_ablation
    from neuroplan.pipeline.context import StageContext

    def run() -> None:
        p = load_params(params)
        base = read_yaml(params)
        spec = load_ablations(settings)
        unknown = [n for n in names or [] if n not in spec.settings]
        if unknown:
            raise ConfigError(
                f"ablation {unknown[0]!r}: not in {settings}; defined: {', '.join(spec.settings)}"
            )
        chosen = [spec.settings[n] for n in names] if names else list(spec.settings.values())
        _check_output_dir(out)  # before hours of training, not after the first setting
        if skip_done:
            chosen = [s for s in chosen if not (out / f"{s.name}.json").is_file()]
        sources, plans = data_sources(base, chosen, d3, tm_test, Path("data/ablations"))
        ctx = StageContext(
            p.tracking, os.environ.get("MLFLOW_TRACKING_URI"), Path.cwd(), params_hash(p), device=device
        )
        ctx.preflight()
        for plan in plans:
            ensure_data(plan, ctx)
        for s in chosen:
            r = run_ablation(s, base, sources[s.name], models, spec.episodes, out, ctx)
            spread = f", seeds {r['seeds']}: SD c {r['c_sd']:.1f}" if len(r["seeds"]) > 1 else ""
            typer.echo(f"{s.name}: c {r['c']:.1f} ± {r['c_se']:.1f} %, m {r['m']:.1f} ± {r['m_se']:.1f} % "
                       f"({r['episodes']} obstacle episodes, D3 {r['d3_trajectories']}{spread})")  # fmt: skip

    _guard(run)
