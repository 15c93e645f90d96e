"""FM-signal diagnosis stage: does the frozen FM stop the arm where the box is (issue 10)?

Its own stage so that the measurement reruns only when the FM/IM or the test sets change, and so
that neither Table 1 nor training has it among their code deps.
"""

from __future__ import annotations

from pathlib import Path

from neuroplan.artifacts import read_meta, write_json
from neuroplan.config import EvalConfig, SceneConfig
from neuroplan.data.schema import read_trajectories, read_transitions
from neuroplan.names import CHECKPOINT
from neuroplan.pipeline.context import StageContext


def diagnose_fm_stage(
    fm_dir: Path,
    im_dir: Path,
    test: Path,
    tm_test: Path,
    metrics_path: Path,
    scene_cfg: SceneConfig,
    eval_cfg: EvalConfig,
    n_timesteps: int,
    ctx: StageContext,
) -> dict:
    """Blocked-joint errors on the FM/IM test set and the straight-line signal on ``eval.episodes``
    obstacle setups of the TM test set -> ``metrics_path`` (JSON) and MLflow."""
    from neuroplan.evaluation.fm_signal import blocked_joint_errors, line_signal
    from neuroplan.models.checkpoint import load_checkpoint

    fm = load_checkpoint(fm_dir / CHECKPOINT, "fm")
    im = load_checkpoint(im_dir / CHECKPOINT, "im")
    # What the pair was trained on, so that runs at other data scales tabulate side by side.
    data = {
        name: {"samples": int(read_meta(d)["counts"]["samples"])}
        for name, d in (("fm", fm_dir), ("im", im_dir))
    }
    metrics = {
        "data": data,
        "blocked_joints": blocked_joint_errors(fm, read_transitions(test), scene_cfg.dq_max),
        "lines": line_signal(
            fm, im, read_trajectories(tm_test), scene_cfg, eval_cfg, n_timesteps, eval_cfg.episodes
        ),
    }
    write_json(metrics_path, metrics)  # before logging: a tracking failure must not cost the result
    with ctx.run("diagnose_fm") as run:
        run.log_metrics(
            {
                f"{g}/{r}/{k}": float(v)
                for g, rows in metrics.items()
                for r, kv in rows.items()
                for k, v in kv.items()
            }
        )
    return metrics
