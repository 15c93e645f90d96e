"""Stage: generate the expert trajectory datasets D3 and the TM test set (SPEC §4)."""

import os

from neuroplan.pipeline.data_stages import generate_trajectories
from neuroplan.pipeline.entry import runtime_option, stage_main

if __name__ == "__main__":
    stage_main(
        __doc__,
        ["d3", "tm_test", "metrics"],
        ["scene", "data", "planner"],
        lambda p, a, ctx: generate_trajectories(
            p.scene, p.data, p.planner, {"d3": a.d3, "tm_test": a.tm_test}, a.metrics, ctx, a.runtime
        ),
        os.environ,
        extra=runtime_option,
    )
