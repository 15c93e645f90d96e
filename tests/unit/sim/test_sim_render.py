"""Rendering: TinyRenderer image shape and that the coloured cube and box are in view."""

from __future__ import annotations

import zlib
from pathlib import Path

import numpy as np

from neuroplan.config import SceneConfig
from neuroplan.sim import Scene, sample_setup
from neuroplan.sim.render import write_png


def test_render_shows_cube_and_box(tmp_path: Path) -> None:
    with Scene(SceneConfig()) as scene:
        scene.load_setup(sample_setup(scene, np.random.default_rng(3), with_obstacle=True))
        img = scene.render(160, 120)
    assert img.shape == (120, 160, 3) and img.dtype == np.uint8
    r, g, b = (img[..., i].astype(int) for i in range(3))
    assert np.count_nonzero((r > 150) & (g < 60) & (b < 60)) > 3  # red cube
    assert np.count_nonzero((b > 100) & (b > r + 40)) > 50  # blue box
    path = tmp_path / "scene.png"
    write_png(path, img)
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    idat = data.index(b"IDAT")
    length = int.from_bytes(data[idat - 4 : idat], "big")
    raw = zlib.decompress(data[idat + 4 : idat + 4 + length])
    assert len(raw) == 120 * (1 + 160 * 3)
