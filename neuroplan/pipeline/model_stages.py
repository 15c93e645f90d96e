"""FM / IM training stages (the FM/IM evaluation, paper Table 1, is in :mod:`.fm_im_eval_stage`)."""

from __future__ import annotations

from pathlib import Path

from neuroplan.artifacts import is_runtime_key, write_json, write_meta, write_runtime
from neuroplan.config import FMConfig, IMConfig, to_dict
from neuroplan.data.schema import read_transitions
from neuroplan.errors import ConfigError
from neuroplan.names import CHECKPOINT
from neuroplan.pipeline.context import StageContext
from neuroplan.pipeline.history import History

CHECKPOINT_SCHEMA = 1


def train_model(
    kind: str,
    cfg: FMConfig | IMConfig,
    data: Path,
    out_dir: Path,
    metrics_path: Path,
    history_path: Path,
    ctx: StageContext,
    runtime_path: Path | None = None,
) -> dict:
    """Train the FM (on D1) or IM (on D2); writes ``out_dir/model.pt``, ``meta.json``, metrics, history.

    Wall-clock figures (train_seconds, samples_per_s) go to MLflow and ``runtime_path`` only, so that
    retraining to a byte-identical model leaves meta.json and the metrics file unchanged.
    """
    from neuroplan.training.fm_im import train_fm, train_im

    if kind not in ("fm", "im"):
        raise ConfigError(f"--kind {kind!r}: use fm or im")
    transitions = read_transitions(data)
    with ctx.run(f"train_{kind}") as run:
        run.log_params({kind: to_dict(cfg)})
        history = History(run)
        train = train_fm if kind == "fm" else train_im
        summary = train(
            transitions, cfg, out_dir, on_metrics=history, progress=ctx.show_progress, device=ctx.device
        )
        history.write(history_path)
        run.log_metrics({f"final/{k}": v for k, v in summary.items()})
        run.log_artifact(out_dir / CHECKPOINT)
    stable = {k: v for k, v in summary.items() if not is_runtime_key(k)}
    write_meta(
        out_dir, CHECKPOINT_SCHEMA, ctx.params_hash, counts={"samples": len(transitions)}, summary=stable
    )
    write_json(metrics_path, stable)
    write_runtime(runtime_path, {k: v for k, v in summary.items() if is_runtime_key(k)}, ctx.project_dir)
    return summary
