"""Stage: write reports/README.md with Tables 1-2 beside the paper, baselines, timing, geometry, figures."""

import os
import platform

from neuroplan.config import PAPER_FAMILY
from neuroplan.pipeline.entry import stage_main
from neuroplan.pipeline.report_stage import report_stage


def _notes(p, ctx) -> dict:
    return {
        "profile": p.profile,
        "params_hash": ctx.params_hash,
        "machine": f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores",
        "episodes": p.eval.episodes,
    }


if __name__ == "__main__":
    stage_main(
        __doc__,
        ["metrics", "reference", "figures", "out"],
        ["eval"],
        lambda p, a, ctx: report_stage(
            a.metrics,
            a.reference,
            a.figures,
            a.out,
            _notes(p, ctx),
            {name: v.family for name, v in p.variants.items()},
            PAPER_FAMILY,
        ),
        os.environ,
    )
