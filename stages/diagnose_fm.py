"""Stage: does the FM stop the arm where the box is? Blocked-joint errors and the straight-line signal."""

import os

from neuroplan.pipeline.entry import stage_main
from neuroplan.pipeline.fm_signal_stage import diagnose_fm_stage

if __name__ == "__main__":
    stage_main(
        __doc__,
        ["fm", "im", "contact", "test", "tm_test", "metrics"],
        ["scene", "eval", "tm"],
        lambda p, a, ctx: diagnose_fm_stage(
            a.fm, a.im, a.test, a.tm_test, a.metrics, p.scene, p.eval, p.tm.n_timesteps, ctx, a.contact
        ),
        os.environ,
    )
