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
    contact_dir: Path | None = None,
) -> dict:
    """Blocked-joint errors on the FM/IM test set and the straight-line signal on ``eval.episodes``
    obstacle setups of the TM test set -> ``metrics_path`` (JSON) and MLflow.

    Beside the paper's recursion and the FM's head, every rectification candidate
    (:data:`~neuroplan.training.rectification.RECTIFICATIONS`) and, with ``contact_dir``, the
    contact head; the heads' reliability curves on the FM/IM test set go to ``calibration``.
    """
    from neuroplan.evaluation.fm_signal import blocked_joint_errors, head_calibration, line_signal
    from neuroplan.models.checkpoint import load_checkpoint
    from neuroplan.models.contact import build_contact
    from neuroplan.sim import Scene
    from neuroplan.training.contact import label_contacts
    from neuroplan.training.joint_keeping import RECTIFICATIONS

    fm = load_checkpoint(fm_dir / CHECKPOINT, "fm")
    im = load_checkpoint(im_dir / CHECKPOINT, "im")
    heads = (
        {"contact": load_checkpoint(contact_dir / CHECKPOINT, "contact", build=build_contact)}
        if contact_dir
        else {}
    )
    transitions = read_transitions(test)
    # What the pair was trained on, so that runs at other data scales tabulate side by side.
    data = {
        name: {"samples": int(read_meta(d)["counts"]["samples"])}
        for name, d in (("fm", fm_dir), ("im", im_dir))
    }
    metrics = {
        "data": data,
        "blocked_joints": blocked_joint_errors(fm, transitions, scene_cfg.dq_max),
        "lines": line_signal(
            fm,
            im,
            read_trajectories(tm_test),
            scene_cfg,
            eval_cfg,
            n_timesteps,
            eval_cfg.episodes,
            RECTIFICATIONS,
            heads,
        ),
    }
    if heads:
        with Scene(scene_cfg) as scene:
            margin = heads["contact"].cfg.margin
            contact = label_contacts(scene, transitions.s, transitions.a, margin)
        labels = {"collided": transitions.collided, "contact": contact}
        metrics["calibration"] = head_calibration({"fm": fm, **heads}, transitions, labels)
    write_json(metrics_path, metrics)  # before logging: a tracking failure must not cost the result
    with ctx.run("diagnose_fm") as run:
        run.log_metrics(dict(_numbers(metrics)))
    return metrics


def _numbers(tree: object, prefix: str = ""):
    """``(slash/joined/path, float)`` for every number in nested dicts and lists."""
    if isinstance(tree, dict):
        for k, v in tree.items():
            yield from _numbers(v, f"{prefix}/{k}" if prefix else str(k))
    elif isinstance(tree, list):
        for i, v in enumerate(tree):
            yield from _numbers(v, f"{prefix}/{i}")
    elif isinstance(tree, (int, float)) and not isinstance(tree, bool):
        yield prefix, float(tree)
