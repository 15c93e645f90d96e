"""Stage ``unscreened``: ``eval.unscreened`` obstacle setups from ``sample_setup`` with no planner in
the loop (:mod:`neuroplan.evaluation.unscreened`), under ``data/unscreened/<family>``."""

from __future__ import annotations

from pathlib import Path

from neuroplan.artifacts import write_meta
from neuroplan.config import SceneConfig
from neuroplan.data.schema import SCHEMA_VERSION
from neuroplan.pipeline.context import StageContext


def unscreened_stage(scene_cfg: SceneConfig, n: int, seed: int, out_dir: Path, ctx: StageContext) -> dict:
    """Write the unscreened set (``n`` obstacle setups drawn with ``seed``) and its meta.json."""
    from neuroplan.evaluation.unscreened import write_unscreened

    records = write_unscreened(Path(out_dir), scene_cfg, n, seed)
    counts = {"trajectories": n, "with_obstacle": n}
    write_meta(out_dir, SCHEMA_VERSION, ctx.params_hash, counts=counts, seed=seed, checksums=records,
               screened_by_planner=False)  # fmt: skip
    return counts


__all__ = ["unscreened_stage"]
