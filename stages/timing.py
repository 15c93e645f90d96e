"""Stage: planning time per query of every planner (each TM single/batched, RRT-Connect, interpolation)."""

import os

from neuroplan.pipeline.entry import stage_main
from neuroplan.pipeline.timing_stage import timing_stage

if __name__ == "__main__":
    stage_main(
        __doc__,
        ["tm", "tm_test", "out"],
        ["scene", "planner", "eval"],
        lambda p, a, ctx: timing_stage(a.tm, a.tm_test, p.scene, p.planner, p.eval, a.out, ctx),
        os.environ,
    )
