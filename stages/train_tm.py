"""Stage: one training phase (supervised | priors | rectify) of one trajectory-model variant."""

import os
from pathlib import Path

from neuroplan.config import TM_PHASES
from neuroplan.pipeline.entry import stage_main
from neuroplan.pipeline.tm_stages import passes_through, train_tm_stage


def _extra(parser) -> None:
    parser.add_argument("--phase", choices=TM_PHASES, required=True)
    parser.add_argument("--variant", required=True)
    parser.add_argument("--init", default="none", help="previous phase's folder, or 'none'")
    parser.add_argument("--fm", type=Path, default=None)
    parser.add_argument("--im", type=Path, default=None)
    parser.add_argument("--distance", type=Path, default=None, help="the distance head's folder")


if __name__ == "__main__":
    stage_main(
        __doc__,
        ["d3", "tm_test", "out", "history"],
        ["tm", "scene"],
        lambda p, a, ctx: train_tm_stage(
            a.phase,
            a.variant,
            p.tm,
            p.variants[a.variant],
            p.scene,
            a.d3,
            a.tm_test,
            None if a.init == "none" else Path(a.init),
            a.fm,
            a.im,
            a.out,
            a.history,
            ctx,
            a.distance,
        ),
        os.environ,
        extra=_extra,
        # A phase with no epochs copies its input: no MLflow run, so no store to check.
        tracked=lambda p, a: not passes_through(p.variants[a.variant], a.phase, a.init != "none"),
    )
