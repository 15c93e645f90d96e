"""Trajectory-model training stages: one DVC stage per (variant, phase), chained
supervised -> priors -> rectify, so that each phase is cached on its own."""

from __future__ import annotations

import shutil
from pathlib import Path

from neuroplan.artifacts import atomic_write, read_meta, write_meta
from neuroplan.config import TM_PHASES, SceneConfig, TMConfig, VariantConfig, to_dict
from neuroplan.data.schema import read_trajectories
from neuroplan.errors import ArtifactError, ConfigError
from neuroplan.names import CHECKPOINT
from neuroplan.pipeline.context import TM_TRAIN_STAGE, StageContext
from neuroplan.pipeline.history import History
from neuroplan.pipeline.model_stages import CHECKPOINT_SCHEMA


def phase_epochs(variant: VariantConfig, phase: str) -> tuple[int, int]:
    """(epochs of this phase, epochs of the phases before it) for a variant."""
    if phase not in TM_PHASES:
        raise ConfigError(f"--phase {phase!r}: use one of {', '.join(TM_PHASES)}")
    before = sum(variant.phase_epochs(p) for p in TM_PHASES[: TM_PHASES.index(phase)])
    return variant.phase_epochs(phase), before


def passes_through(variant: VariantConfig, phase: str, has_init: bool) -> bool:
    """True when a phase trains no epochs and starts from a previous phase's checkpoint: its output
    is that checkpoint, copied (:func:`pass_through_stage`), with neither torch nor MLflow."""
    return has_init and phase_epochs(variant, phase)[0] == 0


def pass_through_stage(
    phase: str,
    name: str,
    variant: VariantConfig,
    init_dir: Path,
    out_dir: Path,
    history_path: Path,
    params_hash: str,
) -> dict:
    """A phase with no epochs: ``init_dir``'s ``model.pt`` byte for byte, its ``meta.json`` as this
    phase's (``epochs`` 0, ``passed_through_from`` the phase it came from), and a one-row history:
    the evaluation the previous phase recorded, at this phase's first step.

    Byte for byte, so the MLflow run that trained the model stays the run its evaluations find (by
    the checkpoint's SHA-256) and the next phase nests under it; this phase gets no MLflow run (it
    trains nothing). The copy's content checksum is verified by whoever loads it.
    """
    src = Path(init_dir) / CHECKPOINT
    if not src.is_file():
        raise ArtifactError(f"{src}: missing; run the {Path(init_dir).name} phase of {name} first")
    before = read_meta(init_dir)
    atomic_write(Path(out_dir) / CHECKPOINT, lambda tmp: shutil.copyfile(src, tmp))
    evals = before.get("eval", {})
    history = History()
    if evals:
        history({f"tm_eval/{k}": v for k, v in evals.items()}, phase_epochs(variant, phase)[1])
    history.write(history_path)
    write_meta(
        out_dir,
        CHECKPOINT_SCHEMA,
        params_hash,
        counts={**before.get("counts", {}), "epochs": 0},
        variant=name,
        phase=phase,
        eval=evals,
        passed_through_from=before.get("passed_through_from", before.get("phase")),
    )
    return {"phase": phase, "epochs": 0, "eval": evals}


def train_tm_stage(
    phase: str,
    name: str,
    tm_cfg: TMConfig,
    variant: VariantConfig,
    scene: SceneConfig,
    d3_path: Path,
    tm_test_path: Path,
    init_dir: Path | None,
    fm_dir: Path | None,
    im_dir: Path | None,
    out_dir: Path,
    history_path: Path,
    ctx: StageContext,
    distance_dir: Path | None = None,
) -> dict:
    """Run one phase of variant ``name``; writes ``out_dir/model.pt`` + ``meta.json`` and a history CSV.
    ``distance_dir``: the distance head a ``collision_head: distance`` variant's rectification weighs."""
    from neuroplan.evaluation.geometric import tm_eval_fn
    from neuroplan.models.checkpoint import load_checkpoint
    from neuroplan.models.distance import build_distance
    from neuroplan.training.tm import train_tm_phase

    epochs, offset = phase_epochs(variant, phase)
    if passes_through(variant, phase, init_dir is not None):
        return pass_through_stage(phase, name, variant, init_dir, out_dir, history_path, ctx.params_hash)
    if variant.rectification != "recursive" or variant.collision_head == "contact":
        raise ConfigError(
            f"variants.{name}: rectification {variant.rectification!r} / collision_head "
            f"{variant.collision_head!r} are trained by `neuroplan ablate` only (they need the scene)"
        )
    weighs_distance = phase == "rectify" and epochs > 0 and variant.collision_head == "distance"
    if weighs_distance and distance_dir is None:
        raise ConfigError(f"variants.{name}: collision_head 'distance' needs --distance (its folder)")
    d3 = read_trajectories(d3_path)
    tm_test = read_trajectories(tm_test_path)
    fm = im = head = None
    if phase == "rectify" and epochs > 0:
        if fm_dir is None or im_dir is None:
            raise ConfigError("rectify phase needs --fm and --im model folders")
        fm = load_checkpoint(Path(fm_dir) / CHECKPOINT, "fm")
        im = load_checkpoint(Path(im_dir) / CHECKPOINT, "im")
        if weighs_distance:
            head = load_checkpoint(Path(distance_dir) / CHECKPOINT, "distance", build=build_distance)
    init = Path(init_dir) / CHECKPOINT if init_dir is not None else None
    with ctx.phase_run(TM_TRAIN_STAGE, name, phase, init) as run:
        run.log_params({"tm": to_dict(tm_cfg), "variant": to_dict(variant)})
        history = History(run)
        eval_fn = tm_eval_fn(tm_test, tm_cfg.eval_queries, tm_cfg.eval_every, epochs)
        summary = train_tm_phase(
            phase, init, d3, fm, im, tm_cfg, variant, epochs, eval_fn, history, out_dir / CHECKPOINT,
            step_offset=offset, progress=ctx.show_progress, device=ctx.device, scene=scene,
            run_hash=ctx.params_hash, contact=head,
        )  # fmt: skip
        history.write(history_path)
        run.record_model(out_dir / CHECKPOINT)
        final = {k: v for k, v in summary.items() if isinstance(v, (int, float))}
        run.log_metrics({f"final/{k}": float(v) for k, v in final.items()})
        run.log_metrics({f"final/{k}": float(v) for k, v in summary.get("eval", {}).items()})
    write_meta(
        out_dir,
        CHECKPOINT_SCHEMA,
        ctx.params_hash,
        counts={"d3": len(d3), "epochs": epochs},
        variant=name,
        phase=phase,
        eval=summary.get("eval", {}),
    )
    return summary
