"""Train the distance head (:mod:`neuroplan.models.distance`) for ablations: ``neuroplan train-distance``.

Not a DVC stage: only ablation settings with ``contact_model: distance`` use it (issue 26's
directional collision term), so the default pipeline does not pay for it. The same data recipe as
the ``train_contact`` stage (its configurations' seed derived from the data section's base seed),
labelled with distances instead of contacts.
"""

from __future__ import annotations

from pathlib import Path

from neuroplan.artifacts import write_json
from neuroplan.config import ContactConfig, SceneConfig
from neuroplan.data.schema import read_trajectories
from neuroplan.names import CHECKPOINT
from neuroplan.seeding import derive_seed


def train_distance(
    scene_cfg: SceneConfig, seed: int, d3: Path, out_dir: Path, progress: bool = True, cost: str = "soft"
) -> dict:
    """Fit the distance head on configurations between ``d3``'s obstacle queries; writes
    ``out_dir/model.pt`` and ``out_dir/summary.json`` (validation errors); returns the summary.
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
    summary = {"configurations": len(s), "d3": str(d3), "cost": cost, **summary}
    write_json(out_dir / "summary.json", summary)
    return summary


__all__ = ["train_distance"]
