"""Train the distance head (:mod:`neuroplan.models.distance`): the ``train_distance`` stage, and
``neuroplan train-distance`` for ablations.

The head ``collision_head: distance`` weighs (TM6, TM6A). The same data recipe as the
``train_contact`` stage (its configurations' seed derived from the data section's base seed),
labelled with PyBullet's robot-box distance instead of contacts: no expert state enters. The stage
fits it on the ``anywhere`` family's D3 (boxes anywhere on the way, so the head sees every side of
the robot near a box) with the hinge cost (:data:`PIPELINE_COST`): zero beyond the planner's 2 cm
clearance, so a TM pays nothing for approaching a goal that lies near the box.
"""

from __future__ import annotations

from pathlib import Path

from neuroplan.artifacts import write_json, write_meta
from neuroplan.config import ContactConfig, SceneConfig
from neuroplan.data.schema import read_trajectories
from neuroplan.names import CHECKPOINT
from neuroplan.pipeline.context import StageContext
from neuroplan.pipeline.model_stages import CHECKPOINT_SCHEMA
from neuroplan.seeding import derive_seed

PIPELINE_COST = "hinge"  # the cost of the pipeline's head (models/distance.py, COSTS)


def fit_distance(
    scene_cfg: SceneConfig, seed: int, d3: Path, out_dir: Path, progress: bool = True, cost: str = "soft"
) -> dict:
    """Fit the distance head on configurations between ``d3``'s obstacle queries; writes
    ``out_dir/model.pt``; returns a summary (counts, validation errors, ``cost``).
    ``cost``: the collision cost the head gives a TM (``soft`` or ``hinge``, models/distance.py)."""
    s0, s_t = read_trajectories(d3).endpoints()  # (N, 29) each; bad input fails before pybullet loads
    from neuroplan.sim import Scene
    from neuroplan.training.contact import contact_configurations
    from neuroplan.training.distance import label_distances, train_distance_head

    s, a, query = contact_configurations(
        s0, s_t, ContactConfig().per_query, scene_cfg.dq_max, derive_seed(seed, "distance")
    )  # (M, 29), (M, 8), (M,)
    with Scene(scene_cfg) as scene:
        dist = label_distances(scene, s, a)  # (M,) metres, capped
    _, summary = train_distance_head(
        s, a, dist, query, scene_cfg, out_path=out_dir / CHECKPOINT, progress=progress, cost=cost
    )
    return {"configurations": len(s), "cost": cost, **summary}


def train_distance(
    scene_cfg: SceneConfig, seed: int, d3: Path, out_dir: Path, metrics_path: Path, ctx: StageContext
) -> dict:
    """The ``train_distance`` stage: :func:`fit_distance` with :data:`PIPELINE_COST`, logged to
    MLflow; writes ``out_dir/model.pt``, ``meta.json`` and ``metrics_path`` (the summary)."""
    with ctx.run("train_distance") as run:
        run.log_params({"distance": {"cost": PIPELINE_COST, "per_query": ContactConfig().per_query}})
        summary = fit_distance(scene_cfg, seed, d3, out_dir, ctx.show_progress, PIPELINE_COST)
        scalars = {k: v for k, v in summary.items() if isinstance(v, (int, float))}
        run.log_metrics({f"final/{k}": v for k, v in scalars.items()})
        run.log_artifact(out_dir / CHECKPOINT)
    counts = {"configurations": summary["configurations"]}
    write_meta(out_dir, CHECKPOINT_SCHEMA, ctx.params_hash, counts=counts, summary=scalars)
    write_json(metrics_path, summary)
    return summary


__all__ = ["PIPELINE_COST", "fit_distance", "train_distance"]
