"""Stage: geometric and simulator evaluation (Cfg and EE+IK modes) of one trajectory-model variant."""

import os

from neuroplan.pipeline.entry import stage_main
from neuroplan.pipeline.eval_stages import evaluate_tm_stage


def _variant(parser) -> None:
    parser.add_argument("--variant", required=True)


if __name__ == "__main__":
    stage_main(
        __doc__,
        ["model", "tm_test", "out", "metrics", "figure"],
        ["scene", "planner", "eval"],
        lambda p, a, ctx: evaluate_tm_stage(
            a.variant, a.model, a.tm_test, p.scene, p.planner, p.eval, a.out, a.metrics, a.figure, ctx
        ),
        os.environ,
        extra=_variant,
    )
