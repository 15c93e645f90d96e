"""Stage: train the contact head on configurations between D3's obstacle queries (no expert states)."""

import os

from neuroplan.pipeline.contact_stage import train_contact
from neuroplan.pipeline.entry import stage_main

if __name__ == "__main__":
    stage_main(
        __doc__,
        ["d3", "out", "metrics"],
        ["scene", "data"],
        lambda p, a, ctx: train_contact(p.scene, p.data.seed, a.d3, a.out, a.metrics, ctx),
        os.environ,
    )
