"""Stage: evaluate FM and IM on the FM/IM test set (paper Table 1, beside the paper's values)."""

import os

from neuroplan.pipeline.entry import stage_main
from neuroplan.pipeline.fm_im_eval_stage import evaluate_fm_im_stage

if __name__ == "__main__":
    stage_main(
        __doc__,
        ["fm", "im", "test", "out", "reference", "metrics"],
        ["fm", "im"],
        lambda _p, a, ctx: evaluate_fm_im_stage(a.fm, a.im, a.test, a.out, a.reference, a.metrics, ctx),
        os.environ,
    )
