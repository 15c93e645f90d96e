"""Offline fit of conservative collision spheres to the iiwa's URDF collision meshes.

Run ``python -m neuroplan.sim.sphere_fit`` to (re)generate :mod:`neuroplan.sim.iiwa_geometry`, the
table the fast checker (:mod:`neuroplan.sim.collision_check`) reads at run time. Nothing here
imports pybullet: the URDF and the STL meshes are read from the ``pybullet_data`` folder as files.

Why the spheres are *conservative* (every point of the PyBullet collision shape lies inside one):

* PyBullet turns each URDF mesh of a moving body into the convex hull of its vertices, grown by a
  collision margin of ``BULLET_MESH_MARGIN``.
* Each link's hull is split into convex pieces (hull intersected with the Voronoi cell of a k-means
  centre of points inside the hull). A ball that holds all vertices of a convex piece holds the
  whole piece, and the pieces cover the hull.
* Each radius is then grown by the margin plus ``COVER_SAFETY``.

So the robot-box distance of the spheres is a lower bound on PyBullet's, and a sphere check never
misses a contact (``benchmarks/collision_check.py`` and the tests verify it against PyBullet).
"""

from __future__ import annotations

import importlib.util
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from neuroplan.sim.geometry import BULLET_MESH_MARGIN, COVER_SAFETY

N_LINKS = 8  # lbr_iiwa_link_0 (base) .. lbr_iiwa_link_7 (flange)
# Spheres per link 0..7: more where a link is long or L-shaped (a trade of speed for tightness).
SPHERES_PER_LINK = (4, 6, 6, 6, 6, 6, 5, 3)
GRID_STEP = 0.004  # m: spacing of the interior points that k-means clusters
KMEANS_ITERATIONS = 40
BALL_ITERATIONS = 2000
FIT_SEED = 0
GENERATED = Path(__file__).with_name("iiwa_geometry.py")


@dataclass(frozen=True)
class Joint:
    """One revolute joint of the URDF: fixed origin (parent link frame) then rotation about ``axis``.

    (Its limits are :data:`neuroplan.codec.THETA_LOWER` / ``THETA_UPPER``.)
    """

    xyz: tuple[float, float, float]
    rpy: tuple[float, float, float]
    axis: tuple[float, float, float]


def kuka_dir() -> Path:
    """``pybullet_data/kuka_iiwa`` located without importing pybullet."""
    spec = importlib.util.find_spec("pybullet_data")
    if spec is None or not spec.submodule_search_locations:
        raise ModuleNotFoundError("pybullet_data (part of the pybullet wheel) is needed to fit the spheres")
    return Path(next(iter(spec.submodule_search_locations))) / "kuka_iiwa"


def read_joints(urdf: Path) -> list[Joint]:
    """The 7 revolute joints of ``kuka_iiwa/model.urdf`` in chain order."""
    joints = []
    for j in ET.parse(urdf).getroot().iter("joint"):
        if j.get("type") != "revolute":
            continue
        origin, axis = j.find("origin"), j.find("axis")
        vec = lambda s: tuple(float(v) for v in s.split())  # noqa: E731
        joints.append(Joint(vec(origin.get("xyz")), vec(origin.get("rpy")), vec(axis.get("xyz"))))
    return joints


def read_stl(path: Path) -> np.ndarray:
    """(3T, 3) float64 vertices of a binary STL file (T triangles)."""
    data = path.read_bytes()
    n = int(np.frombuffer(data, np.uint32, 1, 80)[0])
    rec = np.dtype([("normal", "<f4", 3), ("v", "<f4", (3, 3)), ("attr", "<u2")])
    return np.frombuffer(data, rec, n, 84)["v"].reshape(-1, 3).astype(np.float64)


def _interior_grid(equations: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """(P, 3) grid points inside the hull ``equations`` (F, 4), normal . x + offset <= 0 inside."""
    axes = [np.arange(a, b + GRID_STEP, GRID_STEP) for a, b in zip(lo, hi, strict=True)]
    pts = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    inside = (pts @ equations[:, :3].T + equations[:, 3]).max(axis=1) < 0.0
    return pts[inside]


def _kmeans(pts: np.ndarray, k: int, rng: np.random.Generator) -> np.ndarray:
    """(k, 3) Lloyd's k-means centres of ``pts`` (P, 3), k-means++ seeded from ``rng``."""
    centres = [pts[rng.integers(len(pts))]]
    for _ in range(1, k):
        d2 = ((pts[:, None, :] - np.array(centres)[None]) ** 2).sum(-1).min(axis=1)
        centres.append(pts[rng.choice(len(pts), p=d2 / d2.sum())])
    c = np.array(centres)
    for _ in range(KMEANS_ITERATIONS):
        label = ((pts[:, None, :] - c[None]) ** 2).sum(-1).argmin(axis=1)
        c = np.array([pts[label == j].mean(axis=0) for j in range(k)])
    return c


def _piece_vertices(equations: np.ndarray, centres: np.ndarray, j: int, pts: np.ndarray) -> np.ndarray:
    """(V, 3) vertices of the hull ``equations`` cut to the Voronoi cell of ``centres[j]``."""
    from scipy.spatial import HalfspaceIntersection

    others = np.delete(centres, j, axis=0)
    normal = others - centres[j]  # x . (c_k - c_j) <= (|c_k|^2 - |c_j|^2) / 2
    offset = -((others**2).sum(1) - (centres[j] ** 2).sum()) / 2.0
    halfspaces = np.vstack([equations, np.column_stack([normal, offset])])
    # Interior point: the grid point of this cell farthest inside every halfspace.
    slack = pts @ halfspaces[:, :3].T + halfspaces[:, 3]
    return HalfspaceIntersection(halfspaces, pts[slack.max(axis=1).argmin()]).intersections


def enclosing_ball(v: np.ndarray) -> tuple[np.ndarray, float]:
    """Centre (3,) and radius of a ball holding every point of ``v`` (V, 3) (Badoiu-Clarkson).

    The centre is approximate; the radius is the exact farthest distance from it, so the ball
    always holds all points.
    """
    c = v.mean(axis=0)
    for i in range(BALL_ITERATIONS):
        far = v[np.linalg.norm(v - c, axis=1).argmax()]
        c = c + (far - c) / (i + 2)
    return c, float(np.linalg.norm(v - c, axis=1).max())


def fit_link(vertices: np.ndarray, k: int, rng: np.random.Generator) -> np.ndarray:
    """(k, 4) spheres (x, y, z, r) in the link frame covering the hull of ``vertices`` (V, 3)."""
    from scipy.spatial import ConvexHull

    hull = ConvexHull(vertices)
    pts = _interior_grid(hull.equations, vertices.min(0), vertices.max(0))
    centres = _kmeans(pts, k, rng)
    out = []
    for j in range(k):
        c, r = enclosing_ball(_piece_vertices(hull.equations, centres, j, pts))
        out.append([*c, r + BULLET_MESH_MARGIN + COVER_SAFETY])
    return np.array(out)


def fit_all(seed: int = FIT_SEED) -> tuple[list[Joint], np.ndarray]:
    """The URDF joints and (S, 5) spheres (link, x, y, z, r) of links 0..7, deterministic in ``seed``."""
    d = kuka_dir()
    rng = np.random.default_rng(np.random.SeedSequence(seed))
    rows = []
    for link, k in enumerate(SPHERES_PER_LINK):
        spheres = fit_link(read_stl(d / "meshes" / f"link_{link}.stl"), k, rng)
        rows.extend([link, *s] for s in spheres)
    return read_joints(d / "model.urdf"), np.array(rows)


def render_module(joints: list[Joint], spheres: np.ndarray) -> str:
    """Python source of :mod:`neuroplan.sim.iiwa_geometry`."""
    lines = [
        '"""iiwa kinematics and collision spheres from ``kuka_iiwa/model.urdf`` (GENERATED: do not edit).',
        "",
        "Written by ``python -m neuroplan.sim.sphere_fit``; see that module for why the spheres are",
        "conservative. Units: metres and radians; sphere centres are in the URDF link frames.",
        '"""',
        "",
        "# Revolute joints 1..7: origin xyz, origin rpy (in the parent link frame), axis.",
        "JOINTS = (",
    ]
    lines += [f"    ({j.xyz!r}, {j.rpy!r}, {j.axis!r})," for j in joints]
    lines += [")", "# Collision spheres: (link 0..7, x, y, z, radius).", "SPHERES = ("]
    lines += [f"    ({int(s[0])}, {s[1]:.6f}, {s[2]:.6f}, {s[3]:.6f}, {s[4]:.6f})," for s in spheres]
    lines += [")", ""]
    return "\n".join(lines)


def main() -> None:
    joints, spheres = fit_all()
    GENERATED.write_text(render_module(joints, spheres))
    print(f"wrote {GENERATED}: {len(spheres)} spheres")


if __name__ == "__main__":
    main()
