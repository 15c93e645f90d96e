"""Writing raster images atomically."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from neuroplan.artifacts import atomic_write


def save_png(path: Path, rgb: np.ndarray) -> Path:
    """Write an (H, W, 3) uint8 image as PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.image as mpimg

    return atomic_write(Path(path), lambda tmp: mpimg.imsave(tmp, rgb, format="png"))
