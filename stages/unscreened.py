"""Stage: the unscreened evaluation set of one scene family (obstacle setups from sample_setup, no
planner in the loop)."""

import os

from neuroplan.pipeline.entry import family_option, stage_main
from neuroplan.pipeline.unscreened_data import unscreened_stage

if __name__ == "__main__":
    stage_main(
        __doc__,
        ["out"],
        ["scene", "data", "eval"],
        lambda p, a, ctx: unscreened_stage(
            p.scene.for_family(a.family), p.eval.unscreened, p.data.seed, a.out, ctx
        ),
        os.environ,
        extra=family_option,
    )
