"""Stage: the unscreened evaluation set (obstacle setups from sample_setup, no planner in the loop)."""

import os

from neuroplan.pipeline.entry import stage_main
from neuroplan.pipeline.unscreened_data import unscreened_stage

if __name__ == "__main__":
    stage_main(
        __doc__,
        ["out"],
        ["scene", "data", "eval"],
        lambda p, a, ctx: unscreened_stage(p.scene, p.eval.unscreened, p.data.seed, a.out, ctx),
        os.environ,
    )
