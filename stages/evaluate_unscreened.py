"""Stage: every planner (each TM, TM+hybrid, RRT-Connect, interpolation) on the unscreened set, Cfg mode."""

import os

from neuroplan.pipeline.entry import stage_main
from neuroplan.pipeline.unscreened_stage import evaluate_unscreened_stage

if __name__ == "__main__":
    stage_main(
        __doc__,
        ["tm", "unscreened", "out", "metrics"],
        ["scene", "planner", "eval"],
        lambda p, a, ctx: evaluate_unscreened_stage(
            a.tm, a.unscreened, p.scene, p.planner, p.eval, a.out, a.metrics, ctx, list(p.variants)
        ),
        os.environ,
    )
