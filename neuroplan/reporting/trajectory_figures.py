"""3D figures of planned end-effector paths, like the paper's Figs. 2-3 (exploitation made visible).

Two panels: setups *with* an obstacle (left) and *without* (right). Per path: its waypoints joined by a
thin line, the ground-truth start (green point) and goal (red point), a blue cross where the planned
path starts and an orange cross where it ends. The obstacle (a constant-size oriented box) is drawn as a
translucent box with a wireframe. Uses the object-oriented matplotlib API (no pyplot global state) and
writes the PNG atomically (:func:`neuroplan.artifacts.atomic_write`).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from mpl_toolkits.mplot3d import Axes3D
from mpl_toolkits.mplot3d.art3d import Poly3DCollection

from neuroplan.artifacts import atomic_write
from neuroplan.codec import NO_OBSTACLE_VALUE

# Unit-cube corners and faces (corner indices); the box is scaled, rotated and moved onto them.
_CORNERS = np.array([[x, y, z] for x in (-0.5, 0.5) for y in (-0.5, 0.5) for z in (-0.5, 0.5)])
_FACES = [(0, 1, 3, 2), (4, 5, 7, 6), (0, 1, 5, 4), (2, 3, 7, 6), (0, 2, 6, 4), (1, 3, 7, 5)]


def quat_to_matrix(q: np.ndarray) -> np.ndarray:
    """Unit quaternion (4,) xyzw -> rotation matrix (3, 3)."""
    x, y, z, w = np.asarray(q, dtype=np.float64) / np.linalg.norm(q)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def box_corners(pose: np.ndarray, size: Sequence[float]) -> np.ndarray:
    """Obstacle pose (7,) = xyz + quat xyzw and full extents (3,) -> world corners (8, 3)."""
    pose = np.asarray(pose, dtype=np.float64)
    return (_CORNERS * np.asarray(size, dtype=np.float64)) @ quat_to_matrix(pose[3:7]).T + pose[:3]


def _is_obstacle(pose: np.ndarray | None) -> bool:
    return pose is not None and not np.allclose(pose, NO_OBSTACLE_VALUE)


def _draw_panel(
    ax: Axes3D,
    paths: np.ndarray,
    starts: np.ndarray,
    goals: np.ndarray,
    poses: list[np.ndarray | None],
    box_size: Sequence[float],
    title: str,
) -> None:
    """One 3D panel; ``paths`` (n, T, 3), ``starts``/``goals`` (n, 3), ``poses`` list of (7,) or None."""
    cmap_colors = ["#4c72b0", "#55a868", "#8172b2", "#937860", "#64b5cd", "#8c8c8c"]
    for i, path in enumerate(paths):
        color = cmap_colors[i % len(cmap_colors)]
        ax.plot(path[:, 0], path[:, 1], path[:, 2], color=color, lw=0.6, alpha=0.6)
        ax.scatter(path[:, 0], path[:, 1], path[:, 2], color=color, s=4, alpha=0.8, depthshade=False)
    if len(paths):
        ax.scatter(*starts.T, color="green", s=28, label="start (ground truth)", depthshade=False)
        ax.scatter(*goals.T, color="red", s=28, label="goal (ground truth)", depthshade=False)
        ax.scatter(*paths[:, 0].T, color="blue", marker="x", s=40, label="planned start", depthshade=False)
        ax.scatter(*paths[:, -1].T, color="orange", marker="x", s=40, label="planned end", depthshade=False)
    for pose in poses:
        if not _is_obstacle(pose):
            continue
        corners = box_corners(pose, box_size)
        faces = [[corners[j] for j in face] for face in _FACES]
        ax.add_collection3d(Poly3DCollection(faces, facecolor="grey", edgecolor="black", alpha=0.15, lw=0.5))
    ax.set_title(f"{title} (n={len(paths)})")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    if len(paths):
        ax.legend(loc="upper left", fontsize=6)


def plot_trajectories(
    paths: np.ndarray,
    starts: np.ndarray,
    goals: np.ndarray,
    obstacles: np.ndarray | None,
    box_size: Sequence[float],
    out_path: str | Path,
    title: str,
    max_per_panel: int = 12,
) -> Path:
    """Write a two-panel 3D PNG of planned EE paths and return its path.

    Args:
        paths: (N, T, 3) planned EE waypoints.
        starts, goals: (N, 3) ground-truth start / goal EE positions.
        obstacles: (N, 7) obstacle poses (xyz + quat xyzw; the ``-2`` sentinel = none) or None (no
            obstacle anywhere); decides which panel a path goes to.
        box_size: obstacle full extents (3,) (``SceneConfig.obstacle_size``).
        out_path: PNG destination (parent directories are created).
        title: figure title (e.g. the model name).
        max_per_panel: only the first paths of each panel are drawn so that patterns stay readable.
    """
    paths, starts, goals = (np.asarray(x, dtype=np.float64) for x in (paths, starts, goals))
    n = len(paths)
    poses = [None] * n if obstacles is None else list(np.asarray(obstacles, dtype=np.float64))
    with_obs = np.array([_is_obstacle(p) for p in poses], dtype=bool)
    fig = Figure(figsize=(12, 5.5), dpi=120)
    FigureCanvasAgg(fig)
    fig.suptitle(title)
    for k, (mask, label) in enumerate(((with_obs, "obstacle"), (~with_obs, "no obstacle"))):
        idx = np.flatnonzero(mask)[:max_per_panel]
        ax = fig.add_subplot(1, 2, k + 1, projection="3d")
        _draw_panel(ax, paths[idx], starts[idx], goals[idx], [poses[i] for i in idx], box_size, label)
    out_path = atomic_write(Path(out_path), lambda tmp: fig.savefig(tmp, format="png"))
    return out_path


__all__ = ["box_corners", "plot_trajectories", "quat_to_matrix"]
