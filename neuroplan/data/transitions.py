"""Transition datasets D1, D2 and the FM/IM test set (SPEC §4).

Each shard fills exact per-category quotas (no obstacle / non-colliding / colliding), so the
dataset-level ratios equal the params up to rounding. Colliding transitions are produced on purpose:
find a configuration that penetrates the obstacle near the start-goal joint line, back off along a
direction until free, then command steps back in. Magnet episodes start near the goal
configuration, switch the magnet on (attaching the cube when close enough), move the attached cube
and sometimes release it, so the FM sees attachment dynamics.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pyarrow as pa

from neuroplan.codec import STATE, encode_action
from neuroplan.config import SceneConfig
from neuroplan.data.tables import COLLIDING, NO_OBSTACLE, NON_COLLIDING
from neuroplan.errors import NeuroplanError
from neuroplan.seeding import uniform
from neuroplan.sim.geometry import clamp

CATEGORIES = (NO_OBSTACLE, NON_COLLIDING, COLLIDING)
BACK_OFF_MAX = 64  # longest back-off from a penetrating configuration, in resolution units


@dataclass(frozen=True)
class TransitionJob:
    """A transition dataset to generate (picklable; one per dataset)."""

    scene: SceneConfig
    n_total: int
    shard_size: int
    steps_per_setup: int  # consecutive transitions per setup (1 = one per setup)
    fractions: tuple[float, float, float]  # share of NO_OBSTACLE, NON_COLLIDING, COLLIDING
    magnet_fraction: float

    @property
    def n_shards(self) -> int:
        return -(-self.n_total // self.shard_size)

    def shard_rows(self, index: int) -> int:
        """Rows of shard ``index``: ``shard_size`` except for a shorter last shard."""
        return min((index + 1) * self.shard_size, self.n_total) - index * self.shard_size

    def quotas(self, index: int) -> dict[int, int]:
        """Exact per-category counts of shard ``index`` (cumulative rounding over the dataset)."""
        lo, hi = index * self.shard_size, min((index + 1) * self.shard_size, self.n_total)
        cum = np.cumsum((0.0, *self.fractions))
        out = {}
        for k, cat in enumerate(CATEGORIES):
            out[cat] = _share(hi, cum[k], cum[k + 1]) - _share(lo, cum[k], cum[k + 1])
        return out


def _share(j: int, f0: float, f1: float) -> int:
    """How many of the first ``j`` dataset slots belong to the category spanning [f0, f1)."""
    # The category owns floor(f1 * j) - floor(f0 * j) of the first j slots; summed over the
    # categories this is exactly j, so shards add up to exact dataset-level counts.
    return int(np.floor(f1 * j + 1e-9)) - int(np.floor(f0 * j + 1e-9))


def category_fractions(obstacle_fraction: float, colliding_fraction: float) -> tuple[float, float, float]:
    """(no obstacle, non-colliding, colliding) shares from the two ratios of SPEC §4."""
    free = 1.0 - obstacle_fraction
    return free, obstacle_fraction * (1 - colliding_fraction), obstacle_fraction * colliding_fraction


def _random_action(
    rng: np.random.Generator, theta: np.ndarray, target: np.ndarray, dq_max: float
) -> np.ndarray:
    """Half the time a step towards ``target`` (as planners do), else a uniform random step."""
    if rng.random() < 0.5:
        step = clamp(target - theta, -dq_max, dq_max) + rng.normal(0, 0.2 * dq_max, 7)
    else:
        step = rng.uniform(-1, 1, 7) * dq_max * uniform(rng, 0.2, 1.0)
    return clamp(step, -dq_max, dq_max)


def _near_line(scene, rng: np.random.Generator, setup, noise: float) -> np.ndarray:
    alpha = rng.random()  # = rng.uniform(0, 1), the same double
    theta = (1 - alpha) * setup.theta0 + alpha * setup.theta_goal + rng.normal(0, noise, 7)
    return clamp(theta, scene.lower, scene.upper)


def _free_start(scene, rng: np.random.Generator, setup) -> np.ndarray:
    for _ in range(20):
        theta = _near_line(scene, rng, setup, 0.3)
        if scene.collision_free(theta):
            return theta
    return setup.theta0


def _contact_start(
    scene, rng: np.random.Generator, setup, dq_max: float
) -> tuple[np.ndarray, np.ndarray] | None:
    """A configuration just outside the obstacle (< one step away) and the unit direction back into it."""
    for _ in range(40):
        inside = _near_line(scene, rng, setup, 0.15)
        # Most draws are clear of the box; the spheres settle those (and most others) without PyBullet.
        verdict = scene.obstacle_verdicts(inside[None])[0]
        if verdict > 0 or (verdict == 0 and not scene.penetrates(inside)):
            continue
        direction = rng.normal(0, 1, 7) + (setup.theta_goal - setup.theta0) / 2
        direction /= np.abs(direction).max()
        found = _back_off(scene, inside, direction, 0.25 * dq_max, scene.obstacle_verdicts)
        if found is not None:
            return found, direction
    return None


def _back_off(
    scene,
    inside: np.ndarray,
    direction: np.ndarray,
    resolution: float,
    spheres: Callable[[np.ndarray], np.ndarray] | None = None,
) -> np.ndarray | None:
    """(7,) first clear configuration (to ``resolution`` rad) on the ray ``inside - t * direction``.

    The arm must just clear the box (not the planning clearance): the step back in must reach it.
    Doubling then bisection needs ~2 log2(depth / resolution) queries instead of depth / resolution.
    ``spheres`` (``Scene.obstacle_verdicts``): one batch for the points each phase can probe;
    PyBullet then decides only the points the spheres leave open, with the same outcome.
    """
    known: dict[float, int] = {}

    def at(t: float) -> np.ndarray:
        return clamp(inside - t * direction, scene.lower, scene.upper)

    def prefetch(ts: tuple[float, ...]) -> None:
        if spheres is not None and ts:
            points = clamp(inside - np.array(ts)[:, None] * direction, scene.lower, scene.upper)
            known.update(zip(ts, spheres(points).tolist(), strict=True))

    def penetrates(t: float) -> bool:
        verdict = known.get(t, 0)  # +1 clear, -1 penetrating, 0 unknown
        return verdict < 0 if verdict else scene.penetrates(at(t))

    prefetch(_doubling_steps(resolution))
    lo, hi = 0.0, resolution
    while penetrates(hi):
        lo, hi = hi, 2.0 * hi
        if hi > BACK_OFF_MAX * resolution:
            return None
    prefetch(_bisection_steps(lo, hi, resolution))
    while hi - lo > resolution:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if penetrates(mid) else (lo, mid)
    return at(hi)


# The ray parameters that _back_off can probe, in its own arithmetic (so the floats match exactly).
@functools.cache
def _doubling_steps(resolution: float) -> tuple[float, ...]:
    steps, hi = [], resolution
    while hi <= BACK_OFF_MAX * resolution:
        steps.append(hi)
        hi = 2.0 * hi
    return tuple(steps)


@functools.cache
def _bisection_steps(lo: float, hi: float, resolution: float) -> tuple[float, ...]:
    if hi - lo <= resolution:
        return ()
    mid = 0.5 * (lo + hi)
    return (mid, *_bisection_steps(lo, mid, resolution), *_bisection_steps(mid, hi, resolution))


def _record(rows: dict, setup_id: int, step: int, cat: int, s, a, res) -> None:
    rows["setup_id"].append(setup_id)
    rows["step"].append(step)
    rows["category"].append(cat)
    rows["s"].append(s)
    rows["a"].append(a)
    rows["a_real"].append(res.realised_dtheta)
    rows["s_next"].append(res.state)
    rows["collided"].append(res.collided)
    rows["table_contact"].append(res.table_contact)
    rows["self_collision"].append(res.self_collision)


ROW_KEYS = (
    "setup_id",
    "step",
    "category",
    "s",
    "a",
    "a_real",
    "s_next",
    "collided",
    "table_contact",
    "self_collision",
)
SETUP_ID_STRIDE = 1_000_000  # setup ids are shard * stride + episode: unique across shards
MAX_EPISODES_PER_ROW = 50  # a shard that needs more setups than this per row cannot fill its quotas
MAGNET_START_JITTER = 0.02  # rad: magnet episodes start this close to the goal configuration
MAGNET_FIRST_STEP, MAGNET_STEP = 0.1, 0.6  # x dq_max: the first step stays within magnet reach
MAGNET_ON_P, MAGNET_OFF_P = 0.5, 0.15  # per step: switch on while off, switch off while on
PUSH_SPEED = (0.5, 1.0)  # x dq_max along the contact direction, uniform
PUSH_NOISE = 0.1  # x dq_max: per-joint noise on a push
_THETA, _MGT = STATE["theta"].slice, STATE["mgt"].slice


def _episode_start(
    scene, rng, setup, target: int, job: TransitionJob
) -> tuple[bool, np.ndarray | None] | None:
    """Place the robot for an episode aiming at category ``target``: (magnet episode, push direction
    or None), or None when no contact start was found. The RNG draws are the generator's contract."""
    magnet = target != COLLIDING and rng.random() < job.magnet_fraction
    if magnet:
        scene.reset_robot(setup.theta_goal + rng.normal(0, MAGNET_START_JITTER, 7))
        return True, None
    if target == COLLIDING:
        found = _contact_start(scene, rng, setup, job.scene.dq_max)
        if found is None:
            return None
        theta, direction = found
        scene.reset_robot(theta)
        return False, direction
    scene.reset_robot(_free_start(scene, rng, setup))
    return False, None


def _episode_action(scene, rng, step: int, magnet: bool, direction, theta, setup, dq: float):
    """(dtheta (7,), dmgt) of one step: magnet switching near the cube, a push into the box, or a
    random move."""
    dmgt = 0
    if magnet:
        dtheta = rng.uniform(-1, 1, 7) * dq * (MAGNET_FIRST_STEP if step == 0 else MAGNET_STEP)
        if step == 0 or (not scene.magnet_on and rng.random() < MAGNET_ON_P):
            dmgt = 1
        elif scene.magnet_on and rng.random() < MAGNET_OFF_P:
            dmgt = -1
    elif direction is not None:
        push = direction * dq * uniform(rng, *PUSH_SPEED) + rng.normal(0, PUSH_NOISE * dq, 7)
        dtheta = clamp(push, -dq, dq)
    else:
        dtheta = _random_action(rng, theta, setup.theta_goal, dq)
    return dtheta, dmgt


def generate_transition_shard(
    job: TransitionJob, index: int, seed: np.random.SeedSequence
) -> tuple[pa.Table, dict]:
    """Shard ``index`` of a transition dataset: (table, stats with achieved counts)."""
    from neuroplan.data.schema import transitions_table
    from neuroplan.sim import Scene, sample_setup

    rng = np.random.default_rng(seed)
    quotas = job.quotas(index)
    left = dict(quotas)
    rows: dict[str, list] = {k: [] for k in ROW_KEYS}
    dq = job.scene.dq_max
    episodes, magnet_eps, contact_fail = 0, 0, 0
    with Scene(job.scene) as scene:
        while any(v > 0 for v in left.values()):
            episodes += 1
            if episodes > MAX_EPISODES_PER_ROW * max(job.shard_size, 1):
                raise NeuroplanError(
                    f"transition shard {index}: cannot fill quotas {left}; check scene params"
                )
            open_cats = [c for c in CATEGORIES if left[c] > 0]
            target = open_cats[int(rng.integers(len(open_cats)))]
            setup = sample_setup(scene, rng, with_obstacle=target != NO_OBSTACLE)
            setup_id = index * SETUP_ID_STRIDE + episodes
            scene.place_setup(setup)
            start = _episode_start(scene, rng, setup, target, job)
            if start is None:
                contact_fail += 1
                continue
            magnet, direction = start
            magnet_eps += magnet
            for step in range(job.steps_per_setup):
                s = scene.state()
                dtheta, dmgt = _episode_action(scene, rng, step, magnet, direction, s[_THETA], setup, dq)
                a = encode_action(dtheta, dmgt)
                res = scene.step(dtheta, dmgt)
                cat = (
                    NO_OBSTACLE if not setup.has_obstacle else (COLLIDING if res.collided else NON_COLLIDING)
                )
                if left[cat] > 0:
                    left[cat] -= 1
                    _record(rows, setup_id, step, cat, s, a, res)
    cols = {k: np.array(v) for k, v in rows.items()}
    stats = {
        "counts": {str(c): int(quotas[c]) for c in CATEGORIES},
        "episodes": episodes,
        "magnet_episodes": magnet_eps,
        "contact_search_failures": contact_fail,
        "attached_transitions": int(np.sum(cols["s_next"][:, _MGT] > 0.5)),
    }
    return transitions_table(cols), stats
