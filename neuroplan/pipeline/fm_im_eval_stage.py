"""FM/IM evaluation stage (paper Table 1); apart from training so that neither stage's code deps
include the other's (editing the report tables must not retrain the FM)."""

from __future__ import annotations

from pathlib import Path

from neuroplan.artifacts import write_json
from neuroplan.data.schema import read_transitions
from neuroplan.names import CHECKPOINT
from neuroplan.pipeline.context import StageContext


def evaluate_fm_im_stage(
    fm_dir: Path,
    im_dir: Path,
    test: Path,
    out_dir: Path,
    reference_dir: Path,
    metrics_path: Path,
    ctx: StageContext,
) -> dict:
    """Table 1 on the FM/IM test set, written as Markdown/CSV/LaTeX beside the paper's values."""
    from dataclasses import replace

    from neuroplan.evaluation.fm_im import evaluate_fm_im
    from neuroplan.models.checkpoint import load_checkpoint
    from neuroplan.reporting.reference import load_table1
    from neuroplan.reporting.tables import render_table1, write_rendered

    fm = load_checkpoint(fm_dir / CHECKPOINT, "fm")
    im = load_checkpoint(im_dir / CHECKPOINT, "im")
    table = evaluate_fm_im(fm, im, read_transitions(test))
    rendered = render_table1(table, load_table1(Path(reference_dir) / "table1_fm_im.csv"))
    write_rendered(replace(rendered, name="table"), out_dir)
    metrics = {
        row: {col: float(v) for col, v in vals.items()} for row, vals in table.to_dict(orient="index").items()
    }
    metrics["counts"] = dict(table.attrs.get("counts", {}))
    write_json(metrics_path, metrics)  # before logging: a tracking failure must not cost the result
    with ctx.run("evaluate_fm_im") as run:
        run.log_metrics(
            {f"{r}/{c}": v for r, vals in metrics.items() if r != "counts" for c, v in vals.items()}
        )
    return metrics
