"""Stage: train the distance head on configurations between D3's obstacle queries (no expert states)."""

import os

from neuroplan.pipeline.distance_head import train_distance
from neuroplan.pipeline.entry import stage_main

if __name__ == "__main__":
    stage_main(
        __doc__,
        ["d3", "out", "metrics"],
        ["scene", "data"],
        lambda p, a, ctx: train_distance(p.scene, p.data.seed, a.d3, a.out, a.metrics, ctx),
        os.environ,
    )
