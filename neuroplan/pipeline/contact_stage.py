"""The contact-head training stage: the collision head the new rectification targets weigh (issue 27)."""

from __future__ import annotations

from pathlib import Path

from neuroplan.artifacts import write_json, write_meta
from neuroplan.config import ContactConfig, SceneConfig, to_dict
from neuroplan.data.schema import read_trajectories
from neuroplan.names import CHECKPOINT
from neuroplan.pipeline.context import StageContext
from neuroplan.pipeline.model_stages import CHECKPOINT_SCHEMA
from neuroplan.seeding import derive_seed


def train_contact(
    scene_cfg: SceneConfig, seed: int, d3: Path, out_dir: Path, metrics_path: Path, ctx: StageContext
) -> dict:
    """Train the contact head (:mod:`neuroplan.training.contact`, default :class:`ContactConfig`) on
    configurations along and around the straight lines between ``d3``'s obstacle queries, labelled
    by PyBullet's robot-box distance: no expert state enters. Writes ``out_dir/model.pt``,
    ``meta.json`` and ``metrics_path`` (counts, validation loss, the validation reliability curve).

    ``seed`` is the data section's base seed; the configurations' seed derives from it.
    """
    cfg = ContactConfig()
    s0, s_t = read_trajectories(d3).endpoints()  # (N, 29) each; read first: bad input fails before
    # pybullet loads (its import prints a banner to stderr)
    from neuroplan.sim import Scene
    from neuroplan.training.contact import contact_configurations, label_contacts, train_contact_head

    s, a, query = contact_configurations(
        s0, s_t, cfg.per_query, scene_cfg.dq_max, derive_seed(seed, "contact")
    )  # (M, 29), (M, 8), (M,)
    with Scene(scene_cfg) as scene:
        y = label_contacts(scene, s, a, cfg.margin)  # (M,) bool
    with ctx.run("train_contact") as run:
        run.log_params({"contact": to_dict(cfg)})
        _, summary = train_contact_head(
            s, a, y, query, cfg, scene_cfg, out_dir / CHECKPOINT, device=ctx.device,
            progress=ctx.show_progress,
        )  # fmt: skip
        scalars = {k: v for k, v in summary.items() if isinstance(v, (int, float))}
        run.log_metrics({f"final/{k}": v for k, v in scalars.items()})
        run.log_artifact(out_dir / CHECKPOINT)
    counts = {"configurations": len(s)}
    write_meta(out_dir, CHECKPOINT_SCHEMA, ctx.params_hash, counts=counts, summary=scalars)
    write_json(metrics_path, summary)
    return summary
