"""Stage: generate the expert trajectory datasets D3 and the TM test set of one scene family (SPEC §4)."""

import os

from neuroplan.pipeline.data_stages import generate_trajectories
from neuroplan.pipeline.entry import family_option, runtime_option, stage_main


def _options(parser) -> None:
    family_option(parser)
    runtime_option(parser)


if __name__ == "__main__":
    stage_main(
        __doc__,
        ["d3", "tm_test", "metrics"],
        ["scene", "data", "planner"],
        lambda p, a, ctx: generate_trajectories(
            p.scene.for_family(a.family),
            p.data,
            p.planner,
            {"d3": a.d3, "tm_test": a.tm_test},
            a.metrics,
            ctx,
            a.runtime,
        ),
        os.environ,
        extra=_options,
    )
