"""Stage: generate the transition datasets D1, D2 and the FM/IM test set (SPEC §4)."""

import os

from neuroplan.pipeline.data_stages import generate_transitions
from neuroplan.pipeline.entry import runtime_option, stage_main

if __name__ == "__main__":
    stage_main(
        __doc__,
        ["d1", "d2", "test", "metrics"],
        ["scene", "data"],
        lambda p, a, ctx: generate_transitions(
            p.scene, p.data, {"d1": a.d1, "d2": a.d2, "test": a.test}, a.metrics, ctx, a.runtime
        ),
        os.environ,
        extra=runtime_option,
    )
