"""Stage: RRT-Connect and straight-line interpolation baselines on the TM evaluation episodes."""

import os

from neuroplan.pipeline.entry import stage_main
from neuroplan.pipeline.eval_stages import evaluate_baselines_stage

if __name__ == "__main__":
    stage_main(
        __doc__,
        ["tm_test", "out", "metrics"],
        ["scene", "planner", "eval"],
        lambda p, a, ctx: evaluate_baselines_stage(
            a.tm_test, p.scene, p.planner, p.eval, a.out, a.metrics, ctx
        ),
        os.environ,
    )
