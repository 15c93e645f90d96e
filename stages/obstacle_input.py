"""Stage: a TM's obstacle episodes of every scene family planned with the true, another episode's and
no box (Cfg mode)."""

import os

from neuroplan.pipeline.entry import stage_main
from neuroplan.pipeline.obstacle_input_stage import obstacle_input_stage


def _variant(parser) -> None:
    parser.add_argument("--variant", required=True)


if __name__ == "__main__":
    stage_main(
        __doc__,
        ["model", "tm_test", "metrics"],
        ["scene", "eval"],
        lambda p, a, ctx: obstacle_input_stage(
            a.variant, a.model, a.tm_test, p.families, p.scene, p.eval, a.metrics, ctx
        ),
        os.environ,
        extra=_variant,
    )
