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
  farther than the margin, and within which the inner ball is surely inside it (-1: never).

Compiled once per machine (``cache=True`` keeps the machine code beside this file).
"""

from __future__ import annotations

import math

import numba
import numpy as np

SURELY_FAR, UNKNOWN, SURELY_NEAR = 1, 0, -1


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
def box_verdicts(thetas: np.ndarray, frame: np.ndarray, balls: tuple) -> np.ndarray:
    """(N,) int8 verdicts of ``thetas`` (N, 7) against the box whose world-to-box transform is
    ``frame`` (4, 4); ``balls``: (terms, centres, far2, near2, half extents (3,))."""
    terms, centres, far2, near2, half = balls
    n_links, width = centres.shape[0], centres.shape[1]
    out = np.empty(thetas.shape[0], dtype=np.int8)
    f = np.empty((n_links, 4, 4))
    d2 = np.zeros((n_links, width))
    for n in range(thetas.shape[0]):
        link_frames(thetas[n], frame, terms, f)
        for link in range(n_links):
            for w in range(width):
                d2[link, w] = 0.0
                for a in range(3):
                    e = abs(_in_frame(f, link, centres[link, w], a)) - half[a]
                    if e > 0.0:
                        d2[link, w] += e * e
        out[n] = _verdict(d2, far2, near2)
    return out


@numba.njit(cache=True)
def yaw_box_verdicts(theta: np.ndarray, box_xyz: np.ndarray, yaw: np.ndarray, balls: tuple) -> np.ndarray:
    """(B,) int8 verdicts of one configuration ``theta`` (7,) against B boxes at ``box_xyz`` (B, 3),
    each rotated by ``yaw`` (B,) rad about world z; ``balls`` as for :func:`box_verdicts`."""
    terms, centres, far2, near2, half = balls
    n_links, width = centres.shape[0], centres.shape[1]
    f = np.empty((n_links, 4, 4))
    link_frames(theta, np.eye(4), terms, f)
    world = np.empty((n_links, width, 3))
    for link in range(n_links):
        for w in range(width):
            for a in range(3):
                world[link, w, a] = _in_frame(f, link, centres[link, w], a)
    out = np.empty(box_xyz.shape[0], dtype=np.int8)
    d2 = np.empty((n_links, width))
    for k in range(box_xyz.shape[0]):
        c, s = math.cos(yaw[k]), math.sin(yaw[k])
        for link in range(n_links):
            for w in range(width):
                dx = world[link, w, 0] - box_xyz[k, 0]
                dy = world[link, w, 1] - box_xyz[k, 1]
                # Box-frame coordinates R^T (p - xyz) of the yaw rotation.
                ex = abs(c * dx + s * dy) - half[0]
                ey = abs(c * dy - s * dx) - half[1]
                ez = abs(world[link, w, 2] - box_xyz[k, 2]) - half[2]
                d2[link, w] = max(ex, 0.0) ** 2 + max(ey, 0.0) ** 2 + max(ez, 0.0) ** 2
        out[k] = _verdict(d2, far2, near2)
    return out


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
def balls_apart(
    theta: np.ndarray,
    terms: np.ndarray,
    link: np.ndarray,
    centres: np.ndarray,
    radius: np.ndarray,
    pairs: np.ndarray,
    slack: float,
) -> bool:
    """Whether every ball pair ``pairs`` (P, 2) is more than ``slack`` (m) apart at ``theta`` (7,);
    balls: ``link`` (S,) frame index, ``centres`` (S, 3) in that frame, ``radius`` (S,)."""
    f = np.empty((terms.shape[0] + 1, 4, 4))
    link_frames(theta, np.eye(4), terms, f)
    world = np.empty((link.shape[0], 3))
    for s in range(link.shape[0]):
        for a in range(3):
            world[s, a] = _in_frame(f, link[s], centres[s], a)
    for k in range(pairs.shape[0]):
        i, j = pairs[k, 0], pairs[k, 1]
        d2 = 0.0
        for a in range(3):
            d2 += (world[i, a] - world[j, a]) ** 2
        reach = radius[i] + radius[j] + slack
        if d2 <= reach * reach:
            return False
    return True
