"""Stage: train the forward model (--kind fm, on D1) or the inverse model (--kind im, on D2)."""

import os

from neuroplan.pipeline.entry import runtime_option, stage_main
from neuroplan.pipeline.model_stages import train_model


def _kind(parser) -> None:
    parser.add_argument("--kind", choices=["fm", "im"], required=True)
    runtime_option(parser)


if __name__ == "__main__":
    stage_main(
        __doc__,
        ["data", "out", "metrics", "history"],
        ["{kind}"],
        lambda p, a, ctx: train_model(
            a.kind, getattr(p, a.kind), a.data, a.out, a.metrics, a.history, ctx, a.runtime
        ),
        os.environ,
        extra=_kind,
    )
