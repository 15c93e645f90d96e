"""Compiled loops behind :class:`~neuroplan.sim.sphere_bounds.SphereBounds` (numba, float64).

The data generators ask for sphere verdicts a few configurations at a time, thousands of times per
shard. As numpy array programs those calls cost 30-80 us each, nearly all of it per-operation
overhead; as one compiled loop a call costs about a microsecond, cheap enough to ask the spheres
before every exact PyBullet query. A configuration's loop also stops at the first sphere that
settles it (one inner ball in the box), which numpy's whole-array form cannot.

Layouts (W spheres per link, padded; L = 8 link frames, base .. flange):
- ``terms`` (7, 3, 16): joint i's transform is ``terms[i, 0] + cos(q) terms[i, 1] + sin(q)
  terms[i, 2]``, row-major 4x4;
- ``centres`` (L, W, 3): sphere centres in their link frames;
- ``far2``, ``near2`` (L, W): squared centre-box distances beyond which the outer ball is surely
  farther than the margin, and within which the inner ball is surely inside it (-1: never);
- ``hubs`` (L, 4): per link a ball (centre in the link frame, radius) holding all its outer balls,
  ``reach`` the margin plus slack. A link whose hub is farther than ``reach`` from the box is
  skipped whole: each of its balls would leave the verdict as it is (hub radius >= ball offset +
  outer radius, plus ``HUB_SAFETY`` for the rounding), so the verdicts are the ball-by-ball loop's.

Compiled once per machine (``cache=True`` keeps the machine code beside this file).
"""

from __future__ import annotations

import math

import numba
import numpy as np

SURELY_FAR, UNKNOWN, SURELY_NEAR = 1, 0, -1
HUB_SAFETY = 1e-9  # m added to every hub radius: far above the float error of its distances


@numba.njit(cache=True)
def link_frames(theta: np.ndarray, base: np.ndarray, terms: np.ndarray, out: np.ndarray) -> None:
    """Fill ``out`` (L, 4, 4) with the link frames at ``theta`` (7,) under ``base`` (4, 4)."""
    out[0] = base
    joint = np.empty((4, 4))
    for i in range(terms.shape[0]):
        c, s = math.cos(theta[i]), math.sin(theta[i])
        for m in range(16):
            joint[m // 4, m % 4] = terms[i, 0, m] + c * terms[i, 1, m] + s * terms[i, 2, m]
        for r in range(4):
            for k in range(4):
                acc = 0.0
                for m in range(4):
                    acc += out[i, r, m] * joint[m, k]
                out[i + 1, r, k] = acc


@numba.njit(cache=True)
def frames(thetas: np.ndarray, base: np.ndarray, terms: np.ndarray, n_frames: int) -> np.ndarray:
    """(L, N, 4, 4) link frames of ``thetas`` (N, 7) under ``base`` (4, 4)."""
    out = np.empty((n_frames, thetas.shape[0], 4, 4))
    one = np.empty((n_frames, 4, 4))
    for n in range(thetas.shape[0]):
        link_frames(thetas[n], base, terms, one)
        out[:, n] = one
    return out


@numba.njit(cache=True)
def _sphere_verdict(d2: float, far2: float, near2: float, verdict: int) -> int:
    """The running verdict of a configuration after one more sphere at squared distance ``d2``."""
    if d2 <= near2:
        return SURELY_NEAR
    if d2 <= far2:
        return UNKNOWN
    return verdict


@numba.njit(cache=True)
def _in_frame(f: np.ndarray, link: int, c: np.ndarray, a: int) -> float:
    """Coordinate ``a`` of the point ``c`` (3,), given in frame ``f[link]`` (4, 4), in f's base."""
    p = f[link, a, 3]
    for b in range(3):
        p += f[link, a, b] * c[b]
    return p


@numba.njit(cache=True)
def _verdict(d2: np.ndarray, far2: np.ndarray, near2: np.ndarray) -> int:
    """A configuration's verdict from its balls' squared box distances ``d2`` (L, W): -1 at the
    first inner ball inside the margin, else +1 if every outer ball is beyond it, else 0."""
    verdict = SURELY_FAR
    for link in range(d2.shape[0]):
        for w in range(d2.shape[1]):
            verdict = _sphere_verdict(d2[link, w], far2[link, w], near2[link, w], verdict)
            if verdict == SURELY_NEAR:
                return verdict
    return verdict


@numba.njit(cache=True)
def _box_d2(p0: float, p1: float, p2: float, half: np.ndarray) -> float:
    """Squared distance of a point given in box coordinates to the box of half extents ``half``."""
    e0, e1, e2 = abs(p0) - half[0], abs(p1) - half[1], abs(p2) - half[2]
    return max(e0, 0.0) ** 2 + max(e1, 0.0) ** 2 + max(e2, 0.0) ** 2


@numba.njit(cache=True)
def _frame_d2(f: np.ndarray, link: int, c: np.ndarray, half: np.ndarray) -> float:
    """Squared box distance of the point ``c`` (3,) given in frame ``f[link]``, f being box-based."""
    return _box_d2(_in_frame(f, link, c, 0), _in_frame(f, link, c, 1), _in_frame(f, link, c, 2), half)


@numba.njit(cache=True)
def _hub_clear(d2: float, radius: float, reach: float) -> bool:
    """Whether a hub of ``radius`` at squared box distance ``d2`` is farther than ``reach``."""
    return d2 > 0.0 and math.sqrt(d2) - radius > reach


@numba.njit(cache=True)
def box_verdicts(thetas: np.ndarray, frame: np.ndarray, balls: tuple) -> np.ndarray:
    """(N,) int8 verdicts of ``thetas`` (N, 7) against the box whose world-to-box transform is
    ``frame`` (4, 4); ``balls``: (terms, centres, far2, near2, half extents (3,), hubs, reach)."""
    terms, centres, far2, near2, half, hubs, reach = balls
    n_links, width = centres.shape[0], centres.shape[1]
    out = np.empty(thetas.shape[0], dtype=np.int8)
    f = np.empty((n_links, 4, 4))
    d2 = np.zeros((n_links, width))
    for n in range(thetas.shape[0]):
        link_frames(thetas[n], frame, terms, f)
        for link in range(n_links):
            skip = _hub_clear(_frame_d2(f, link, hubs[link], half), hubs[link, 3], reach)
            for w in range(width):
                # A skipped link's balls are all beyond far2: infinity leaves the verdict as it is.
                d2[link, w] = np.inf if skip else _frame_d2(f, link, centres[link, w], half)
        out[n] = _verdict(d2, far2, near2)
    return out


@numba.njit(cache=True)
def yaw_box_verdicts(theta: np.ndarray, box_xyz: np.ndarray, yaw: np.ndarray, balls: tuple) -> np.ndarray:
    """(B,) int8 verdicts of one configuration ``theta`` (7,) against B boxes at ``box_xyz`` (B, 3),
    each rotated by ``yaw`` (B,) rad about world z; ``balls`` as for :func:`box_verdicts`."""
    terms, centres, far2, near2, half, hubs, reach = balls
    n_links, width = centres.shape[0], centres.shape[1]
    f = np.empty((n_links, 4, 4))
    link_frames(theta, np.eye(4), terms, f)
    world = np.empty((n_links, width + 1, 3))  # the link's balls, then its hub
    for link in range(n_links):
        for w in range(width + 1):
            c = centres[link, w] if w < width else hubs[link]
            for a in range(3):
                world[link, w, a] = _in_frame(f, link, c, a)
    out = np.empty(box_xyz.shape[0], dtype=np.int8)
    d2 = np.empty((n_links, width))
    for k in range(box_xyz.shape[0]):
        c, s = math.cos(yaw[k]), math.sin(yaw[k])
        for link in range(n_links):
            skip = _hub_clear(_yaw_d2(world[link, width], box_xyz[k], c, s, half), hubs[link, 3], reach)
            for w in range(width):
                d2[link, w] = np.inf if skip else _yaw_d2(world[link, w], box_xyz[k], c, s, half)
        out[k] = _verdict(d2, far2, near2)
    return out


@numba.njit(cache=True)
def _yaw_d2(p: np.ndarray, xyz: np.ndarray, c: float, s: float, half: np.ndarray) -> float:
    """Squared distance of the world point ``p`` (3,) to the box at ``xyz`` (3,) rotated by the yaw
    of cosine ``c`` and sine ``s``: box coordinates R^T (p - xyz)."""
    dx, dy = p[0] - xyz[0], p[1] - xyz[1]
    return _box_d2(c * dx + s * dy, c * dy - s * dx, p[2] - xyz[2], half)


@numba.njit(cache=True)
def tool_frame(theta: np.ndarray, terms: np.ndarray, n_frames: int, offset: float) -> np.ndarray:
    """(4, 4) last link frame at ``theta`` (7,) moved ``offset`` (m) along its z axis: the EE point
    and flange orientation for the tool offset of :func:`~neuroplan.sim.geometry.tool_offset`."""
    f = np.empty((n_frames, 4, 4))
    link_frames(theta, np.eye(4), terms, f)
    out = f[n_frames - 1].copy()
    for a in range(3):
        out[a, 3] += offset * out[a, 2]
    return out


@numba.njit(cache=True)
def lowest_ball(theta: np.ndarray, terms: np.ndarray, centres: np.ndarray, outer: np.ndarray) -> float:
    """Lowest world z (m) reached by the outer balls of links 1 .. L-1 (the base excepted) at
    ``theta`` (7,); ``outer`` (L, W): the outer radii."""
    n_links, width = centres.shape[0], centres.shape[1]
    f = np.empty((n_links, 4, 4))
    link_frames(theta, np.eye(4), terms, f)
    low = np.inf
    for link in range(1, n_links):
        for w in range(width):
            low = min(low, _in_frame(f, link, centres[link, w], 2) - outer[link, w])
    return low


@numba.njit(cache=True)
def balls_apart(theta: np.ndarray, balls: tuple, slack: float) -> bool:
    """Whether every ball pair of ``balls`` is more than ``slack`` (m) apart at ``theta`` (7,).

    ``balls``: (terms, ``link`` (S,) frame index, ``centres`` (S, 3) in that frame, ``radius`` (S,),
    ``pairs`` (P, 2) sorted by body pair, ``groups`` (G, 4) rows (first pair, end pair, body a,
    body b), ``hub_link`` (H,) frame of each body, ``hubs`` (H, 4) a ball per body holding its
    balls). A body pair whose hubs are more than ``slack`` apart is skipped whole: its ball pairs
    are then apart too, so the answer is the pair-by-pair loop's.
    """
    terms, link, centres, radius, pairs, groups, hub_link, hubs = balls
    f = np.empty((terms.shape[0] + 1, 4, 4))
    link_frames(theta, np.eye(4), terms, f)
    world = np.empty((link.shape[0], 3))
    for s in range(link.shape[0]):
        for a in range(3):
            world[s, a] = _in_frame(f, link[s], centres[s], a)
    hub = np.empty((hubs.shape[0], 3))
    for b in range(hubs.shape[0]):
        for a in range(3):
            hub[b, a] = _in_frame(f, hub_link[b], hubs[b], a)
    for g in range(groups.shape[0]):
        first, end, body_a, body_b = groups[g, 0], groups[g, 1], groups[g, 2], groups[g, 3]
        if _d2(hub[body_a], hub[body_b]) > (hubs[body_a, 3] + hubs[body_b, 3] + slack) ** 2:
            continue
        for k in range(first, end):
            i, j = pairs[k, 0], pairs[k, 1]
            reach = radius[i] + radius[j] + slack
            if _d2(world[i], world[j]) <= reach * reach:
                return False
    return True


@numba.njit(cache=True)
def _d2(p: np.ndarray, q: np.ndarray) -> float:
    """Squared distance of two points (3,)."""
    return (p[0] - q[0]) ** 2 + (p[1] - q[1]) ** 2 + (p[2] - q[2]) ** 2
