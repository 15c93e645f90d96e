"""Self contact for batches of configurations: the scene's verdicts, certified in bulk where possible.

``Scene``'s self-contact query certifies one configuration at a time (collision balls, then the
wrist grid of :class:`~neuroplan.sim.wrist.WristCertificate`, then PyBullet); called row by row
on a densified path, its Python overhead is most of a verified plan's time. :class:`SelfContact`
runs the ball certificate on all N rows at once (numpy, the sphere checker's forward kinematics):

- every ball pair PyBullet would check, but those across the wrist, is grouped by body pair; a
  body pair whose bounding balls (hubs) are apart at a row is apart there whole;
- the two wrist pairs go to the wrist grid (:meth:`WristCertificate.clear`, one cell look-up);
- only rows neither certificate settles ask the scene (PyBullet decides): the verdicts are the
  scene's own.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from neuroplan.config import SceneConfig
from neuroplan.sim.collision_check import N_FRAMES, TOOL_SPHERES, SphereChecker
from neuroplan.sim.sphere_bounds import SELF_SLACK, WRIST_BODIES

if TYPE_CHECKING:
    from neuroplan.sim import Scene

BALL_BLOCK = 512  # rows per block of the ball test: (ball pairs, 3, rows) float64 stays ~10 MB
SMALL_BATCH = 16  # up to this many rows the scene's own per-row query is faster than the bulk pass
_WORLD = np.concatenate([np.eye(3), np.zeros((3, 1))], axis=1)[None]  # (1, 3, 4): base at the origin


_WRISTS: dict[str, object] = {}  # one wrist grid (and its PyBullet client) per scene config and process


def _wrist(cfg: SceneConfig):
    """The process's :class:`~neuroplan.sim.wrist.WristCertificate` for ``cfg`` (its cells stay measured)."""
    from neuroplan.sim.wrist import WristCertificate

    key = repr(cfg)  # the config holds lists: not hashable itself
    if key not in _WRISTS:
        _WRISTS[key] = WristCertificate(cfg)
    return _WRISTS[key]


class SelfContact:
    """``contact(scene, thetas (N, 7)) -> (N,) bool``: two non-adjacent links touch (module docstring)."""

    def __init__(self, cfg: SceneConfig, checker: SphereChecker) -> None:
        self.checker = checker
        self.wrist = _wrist(cfg)
        sph = checker.spheres
        body = sph.link.copy()
        body[-TOOL_SPHERES:] = N_FRAMES  # the magnet's balls: a body of their own (as PyBullet sees it)
        self.members = [np.flatnonzero(body == b) for b in range(N_FRAMES + 1)]
        # Hub of a body: the mean of its ball centres (rigid in its frame, so the world mean is the
        # world hub) and the radius holding its balls.
        self.hub_r = np.array(
            [
                np.max(np.linalg.norm(sph.centre[m] - sph.centre[m].mean(axis=0), axis=1) + sph.radius[m])
                for m in self.members
            ]
        )
        self.pairs = [
            (a, b, (sph.radius[self.members[a], None] + sph.radius[None, self.members[b]] + SELF_SLACK) ** 2)
            for a in range(N_FRAMES + 1)
            for b in range(a + 2, N_FRAMES + 1)
            if (a, b) not in WRIST_BODIES
        ]  # (body a, body b, (n_a, n_b) squared reach); parent-child pairs are not checked
        self.pair_a = np.array([a for a, _, _ in self.pairs])
        self.pair_b = np.array([b for _, b, _ in self.pairs])
        self.hub_reach2 = (self.hub_r[self.pair_a] + self.hub_r[self.pair_b] + SELF_SLACK) ** 2  # (P,)
        # Every ball pair of every body pair, flat: sphere rows i, j, squared reach; ball_rows[k] are
        # body pair k's entries (contiguous, so a pair's verdict is one reduceat).
        ij = [np.stack(np.meshgrid(self.members[a], self.members[b], indexing="ij"), -1).reshape(-1, 2)
              for a, b, _ in self.pairs]  # fmt: skip
        self.ball_i, self.ball_j = np.concatenate(ij).T
        self.ball_reach2 = np.concatenate([r2.reshape(-1) for _, _, r2 in self.pairs])
        ends = np.cumsum([len(x) for x in ij])
        self.ball_rows = [np.arange(e - len(x), e) for x, e in zip(ij, ends, strict=True)]
        mean = np.zeros((len(self.members), len(body)))  # (bodies, S): hub = mean of the body's centres
        for b, m in enumerate(self.members):
            mean[b, m] = 1.0 / len(m)
        self.mean = mean

    def balls_apart(self, thetas: np.ndarray) -> np.ndarray:
        """(N,) bool: every checked ball pair but the wrist's is more than ``SELF_SLACK`` apart.

        A body pair is apart at a row when its hubs are (one test per pair), else when each of its
        ball pairs is; the ball pairs of every body pair whose hubs come near at some row of a block
        of ``BALL_BLOCK`` rows are tested in one array operation (a loop over body pairs cost ~2 ms
        a verified query; blocks bound the memory of a batch's many rows)."""
        return np.concatenate(
            [self._apart(thetas[i : i + BALL_BLOCK]) for i in range(0, len(thetas), BALL_BLOCK)]
            or [np.ones(0, dtype=bool)]
        )

    def _apart(self, thetas: np.ndarray) -> np.ndarray:
        """:meth:`balls_apart` of at most ``BALL_BLOCK`` rows ``thetas`` (n, 7)."""
        n = len(thetas)
        c = self.checker.centres(thetas, _WORLD).astype(np.float64)  # (S, 3, n)
        hubs = (self.mean @ c.reshape(len(c), 3 * n)).reshape(-1, 3, n)  # (bodies, 3, n)
        near = ((hubs[self.pair_a] - hubs[self.pair_b]) ** 2).sum(axis=1) <= self.hub_reach2[
            :, None
        ]  # (P, n)
        pairs = np.flatnonzero(near.any(axis=1))
        if len(pairs) == 0:
            return np.ones(n, dtype=bool)
        balls = np.concatenate([self.ball_rows[k] for k in pairs])  # ball pairs of those body pairs
        d2 = ((c[self.ball_i[balls]] - c[self.ball_j[balls]]) ** 2).sum(axis=1)  # (Q, n)
        clear = d2 > self.ball_reach2[balls, None]  # (Q, n)
        starts = np.concatenate([[0], np.cumsum([len(self.ball_rows[k]) for k in pairs])[:-1]])
        pair_clear = np.logical_and.reduceat(clear, starts, axis=0)  # (len(pairs), n)
        return (pair_clear | ~near[pairs]).all(axis=0)

    def contact(self, scene: Scene, thetas: np.ndarray) -> np.ndarray:
        """(N,) bool self contact of ``thetas`` (N, 7) (inside the joint limits)."""
        thetas = np.atleast_2d(np.asarray(thetas, dtype=np.float64))
        if len(thetas) <= SMALL_BATCH:  # the scene's compiled per-row certificate is faster here
            return np.array([_scene_says(scene, q) for q in thetas], dtype=bool)
        sure = self.balls_apart(thetas)
        sure[sure] = _wrist_clear(self.wrist, thetas[sure])
        out = np.zeros(len(thetas), dtype=bool)
        for i in np.flatnonzero(~sure):
            out[i] = _scene_says(scene, thetas[i])
        return out


def _wrist_clear(wrist, thetas: np.ndarray) -> np.ndarray:
    """(N,) :meth:`WristCertificate.clear` of each row of ``thetas`` (N, 7), by one vectorised look-up
    of its grid cells; a cell not yet measured is measured once, through ``clear`` itself. Reading the
    grid directly is private for the reason :func:`_scene_says` gives (a public batch method would
    change sim/wrist.py, which the data stages import)."""
    from neuroplan.sim.wrist import CELLS_A, CELLS_B, UNMEASURED

    (lo5, lo6), (hi5, hi6), (w5, w6) = wrist._grid
    q5, q6 = thetas[:, 5], thetas[:, 6]
    inside = (lo5 <= q5) & (q5 <= hi5) & (lo6 <= q6) & (q6 <= hi6)
    # astype truncates toward zero, as clear's int() does; rows outside the limits are masked.
    i = np.clip(((q5 - lo5) / w5).astype(np.int64), 0, CELLS_A[0] - 1)
    j = np.clip(((q6 - lo6) / w6).astype(np.int64), 0, CELLS_A[1] - 1)
    k = np.clip(((q6 - lo6) / wrist._width_b).astype(np.int64), 0, CELLS_B - 1)

    b = wrist._b[k]
    todo = inside & ((b == UNMEASURED) | ((b == 1) & (wrist._a[i, j] == UNMEASURED)))
    if todo.any():
        cells = np.stack([i, j, k], axis=1)[todo]
        _, first = np.unique(cells, axis=0, return_index=True)
        for r in np.flatnonzero(todo)[first]:
            wrist.clear(thetas[r])
    return inside & (wrist._b[k] == 1) & (wrist._a[i, j] == 1)


def _scene_says(scene: Scene, theta: np.ndarray) -> bool:
    """The scene's own self-contact query at ``theta`` (7,). It is private only because making it
    public would change the data stages' code (sim/scene.py) and so regenerate the datasets."""
    return scene._self_contact(theta)


__all__ = ["SelfContact"]
