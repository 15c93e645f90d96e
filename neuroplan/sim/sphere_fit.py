"""Offline fit of conservative collision spheres to the iiwa's URDF collision meshes.

Run ``python -m neuroplan.sim.sphere_fit`` to (re)generate :mod:`neuroplan.sim.iiwa_geometry`, the
table the fast checker (:mod:`neuroplan.sim.collision_check`) reads at run time. Nothing here
imports pybullet: the URDF and the STL meshes are read from the ``pybullet_data`` folder as files.

Why the spheres are *conservative* (every point of the PyBullet collision shape lies inside one):

* PyBullet turns each URDF mesh of a moving body into the convex hull of its vertices, grown by a
  collision margin of ``BULLET_MESH_MARGIN``.
* Each link's hull is split into convex pieces by planes (:func:`fit_link`). A ball that holds
  all vertices of a convex piece holds the whole piece, and the pieces cover the hull.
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

# Spheres per link 0..7 (more spheres: tighter fit, slower checks; 2x these bought ~1 point of
# false positives, benchmarks/collision_check.py).
SPHERES_PER_LINK = (4, 8, 8, 8, 8, 8, 8, 3)
MIN_PIECE_DEPTH = 1e-9  # m: a Voronoi piece thinner than this has no interior
BALL_ITERATIONS = 20000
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


def _chebyshev_centre(halfspaces: np.ndarray) -> np.ndarray | None:
    """(3,) point deepest inside ``halfspaces`` (H, 4) (``n . x + d <= 0``), None if no interior."""
    from scipy.optimize import linprog

    norm = np.linalg.norm(halfspaces[:, :3], axis=1, keepdims=True)
    res = linprog(
        c=[0.0, 0.0, 0.0, -1.0],  # maximise the inscribed radius
        A_ub=np.hstack([halfspaces[:, :3], norm]),
        b_ub=-halfspaces[:, 3],
        bounds=[(None, None)] * 3 + [(0.0, None)],
    )
    return res.x[:3] if res.status == 0 and res.x[3] > MIN_PIECE_DEPTH else None


def _piece(halfspaces: np.ndarray) -> np.ndarray | None:
    """(V, 3) vertices of the convex piece ``halfspaces`` (H, 4); None if it has no interior.

    A piece without interior lies on the boundary of its (closed) sibling, which covers it.
    """
    from scipy.spatial import HalfspaceIntersection

    inner = _chebyshev_centre(halfspaces)
    return None if inner is None else HalfspaceIntersection(halfspaces, inner).intersections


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


@dataclass(frozen=True)
class _Leaf:
    """One convex piece of a link hull and the ball that holds it."""

    halfspaces: np.ndarray  # (H, 4) hull facets plus the cuts that made this piece
    centre: np.ndarray  # (3,)
    radius: float
    depth: float  # distance of the centre to the hull's boundary: the inscribed ball's radius
    excess: float  # radius - depth: how far the ball can stick out of the hull


def _leaf(halfspaces: np.ndarray, hull_eq: np.ndarray) -> _Leaf | None:
    v = _piece(halfspaces)
    if v is None:
        return None
    c, r = enclosing_ball(v)
    depth = max(0.0, float(-(hull_eq[:, :3] @ c + hull_eq[:, 3]).max()))
    return _Leaf(halfspaces, c, r, depth, r - depth)


def _split(leaf: _Leaf, hull_eq: np.ndarray) -> list[_Leaf]:
    """The two halves of ``leaf`` cut through its vertex centroid across its longest axis."""
    v = _piece(leaf.halfspaces)
    m = v.mean(axis=0)
    u = np.linalg.eigh(np.cov((v - m).T))[1][:, -1]  # principal direction of the vertices
    halves = (np.vstack([leaf.halfspaces, [*(sgn * u), -sgn * (u @ m)]]) for sgn in (1.0, -1.0))
    return [x for x in (_leaf(h, hull_eq) for h in halves) if x is not None]


def fit_link(vertices: np.ndarray, k: int) -> np.ndarray:
    """(<= k, 5) spheres (x, y, z, r, r_in) in the link frame: the balls of radius r cover the hull of
    ``vertices`` (V, 3); the concentric balls of radius r_in lie inside it.

    Greedy binary space partition: the piece whose ball sticks out farthest beyond the hull is cut
    in two, until there are ``k`` pieces. The pieces always partition the hull.
    """
    from scipy.spatial import ConvexHull

    eq = ConvexHull(vertices).equations
    leaves = [_leaf(eq, eq)]
    while len(leaves) < k:
        worst = max(range(len(leaves)), key=lambda i: leaves[i].excess)
        leaves[worst : worst + 1] = _split(leaves[worst], eq)
    return np.array([[*x.centre, x.radius + BULLET_MESH_MARGIN + COVER_SAFETY, x.depth] for x in leaves])


def fit_all() -> tuple[list[Joint], np.ndarray]:
    """The URDF joints and (S, 6) spheres (link, x, y, z, r, r_in) of links 0..7 (deterministic)."""
    d = kuka_dir()
    joints = read_joints(d / "model.urdf")
    rows = []
    for link, k in enumerate(SPHERES_PER_LINK):
        spheres = fit_link(read_stl(d / "meshes" / f"link_{link}.stl"), k)
        rows.extend([link, *s] for s in spheres)
    return joints, np.array(rows)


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
    lines += [
        ")",
        "# Collision spheres: (link 0..7, x, y, z, radius holding the hull, radius inside the hull).",
        "SPHERES = (",
    ]
    # Rounded outward (covering radius up, inner radius down) so that both stay true.
    up, down = (lambda v: np.ceil(v * 1e6) / 1e6), (lambda v: np.floor(v * 1e6) / 1e6)
    lines += [
        f"    ({int(s[0])}, {s[1]:.6f}, {s[2]:.6f}, {s[3]:.6f}, {up(s[4]):.6f}, {down(s[5]):.6f}),"
        for s in spheres
    ]
    lines += [")", ""]
    return "\n".join(lines)


def main() -> None:
    joints, spheres = fit_all()
    GENERATED.write_text(render_module(joints, spheres))
    print(f"wrote {GENERATED}: {len(spheres)} spheres")


if __name__ == "__main__":
    main()
