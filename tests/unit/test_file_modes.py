"""Outputs written through a temp file get the mode a plain open() gives, not mkstemp's 0600
(issue 14 item 7): checkpoints, figures and every atomic_write."""

from __future__ import annotations

import os
import stat
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from neuroplan.artifacts import write_text
from neuroplan.config import SceneConfig, TMConfig, VariantConfig
from neuroplan.models.tm_inference import save_tm
from neuroplan.reporting.trajectory_figures import plot_trajectories
from neuroplan.training.tm import new_tm


@pytest.fixture
def umask_022() -> Iterator[int]:
    old = os.umask(0o022)
    yield 0o644
    os.umask(old)


def _mode(path: Path) -> int:
    return stat.S_IMODE(path.stat().st_mode)


def test_checkpoint_mode(tmp_path: Path, umask_022: int) -> None:
    path = tmp_path / "model.pt"
    save_tm(
        path,
        new_tm(TMConfig(n_timesteps=3, d_shared=4), VariantConfig(n_gru=1, d_gru=4)),
        scene=SceneConfig(),
    )
    assert _mode(path) == umask_022


def test_figure_mode(tmp_path: Path, umask_022: int) -> None:
    paths = np.random.default_rng(0).normal(size=(2, 4, 3)) * 0.05
    out = plot_trajectories(paths, paths[:, 0], paths[:, -1], None, (0.1, 0.3, 0.2), tmp_path / "f.png", "t")
    assert _mode(out) == umask_022


def test_atomic_write_keeps_an_existing_mode(tmp_path: Path, umask_022: int) -> None:
    path = write_text(tmp_path / "a.txt", "one")
    assert _mode(path) == umask_022
    path.chmod(0o640)
    write_text(path, "two")
    assert _mode(path) == 0o640 and path.read_text() == "two"
