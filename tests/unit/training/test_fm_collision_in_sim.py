"""The FM collision head trained on real PyBullet labels: a path through the box scores higher
than a path beside it (issue 10). One real setup, its own small dataset, a small real FM."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from neuroplan.codec import encode_action
from neuroplan.config import FMConfig, SceneConfig, TrainConfig
from neuroplan.data.tables import COLLIDING, NON_COLLIDING, Transitions
from neuroplan.evaluation.fm_signal import _collision_score  # max p_col along a path, as the stage scores it
from neuroplan.models import load_checkpoint
from neuroplan.planning import interpolate
from neuroplan.sim import Scene, Setup, sample_setup
from neuroplan.training import train_fm

WAYPOINTS = 40  # steps of ~0.05 rad along a start->goal line
NEAR_BOX = 0.015  # m: every other training start lies this close to the box
ROWS = 1500


def _line(setup: Setup, shift: float) -> np.ndarray:
    """(WAYPOINTS, 7) the start->goal joint line with joint 0 (the base) turned by ``shift`` rad."""
    th = interpolate(setup.theta0, setup.theta_goal, n=WAYPOINTS)
    th[:, 0] += shift
    return th


def _blocked_setup(scene: Scene, rng: np.random.Generator) -> tuple[Setup, float]:
    """A setup whose straight line passes through the box, and a base turn that clears it by 5 cm."""
    for _ in range(50):
        setup = sample_setup(scene, rng, with_obstacle=True)
        scene.load_setup(setup)
        if not any(scene.penetrates(q) for q in _line(setup, 0.0)):
            continue
        for shift in (0.4, -0.4, 0.7, -0.7, 1.0, -1.0):
            if all(scene.collision_free(q, 0.05) for q in _line(setup, shift)):
                return setup, shift
    raise AssertionError("no setup with a blocked line and a clear detour in 50 draws")


def _transitions(scene: Scene, setup: Setup, rng: np.random.Generator) -> Transitions:
    """ROWS simulator steps along the line's direction from starts near it (half within NEAR_BOX)."""
    dq = scene.cfg.dq_max
    u = setup.theta_goal - setup.theta0
    u = u / np.abs(u).max()
    s, a, real, nxt, cat = [], [], [], [], []
    while len(s) < ROWS:
        alpha = rng.uniform()
        th = (1 - alpha) * setup.theta0 + alpha * setup.theta_goal + rng.normal(0, 0.05, 7)
        th[0] += rng.normal(0, 0.4)
        th = np.clip(th, scene.lower, scene.upper)
        dist = scene.obstacle_distance(th)
        if dist <= 0 or (len(s) % 2 == 0 and dist > NEAR_BOX):
            continue
        scene.reset_robot(th)
        s.append(scene.state())
        dth = np.clip(rng.choice([-1.0, 1.0]) * u * dq + rng.normal(0, 0.3 * dq, 7), -dq, dq)
        res = scene.step(dth, 0)
        a.append(encode_action(dth, 0))
        real.append(res.realised_dtheta)
        nxt.append(res.state)
        cat.append(COLLIDING if res.collided else NON_COLLIDING)
    # One setup id per row, so the seeded split by setup has a validation set.
    return Transitions(np.arange(ROWS), np.array(cat, np.int8), *map(np.array, (s, a, real, nxt)))


def _path_states(scene: Scene, thetas: np.ndarray) -> np.ndarray:
    """(L, 29) simulator states at the joint path ``thetas`` (L, 7), setup as loaded."""
    out = []
    for q in thetas:
        scene.reset_robot(q)
        out.append(scene.state())
    return np.array(out)


def test_a_trained_collision_head_scores_the_path_through_the_box_above_the_one_beside_it(
    tmp_path: Path,
) -> None:
    rng = np.random.default_rng(0)
    with Scene(SceneConfig()) as scene:
        setup, shift = _blocked_setup(scene, rng)
        data = _transitions(scene, setup, rng)
        through = _path_states(scene, _line(setup, 0.0))
        beside = _path_states(scene, _line(setup, shift))
    assert 0.05 < data.collided.mean() < 0.5  # the simulator's own labels, both kinds present
    train = TrainConfig(lr=3e-3, batch_size=64, epochs=15, patience=0, seed=0)
    train_fm(
        data,
        FMConfig(trunk=[64], head_hidden=32, collision_weight=1.0, train=train),
        tmp_path,
        progress=False,
    )
    fm = load_checkpoint(tmp_path / "model.pt", "fm")
    with torch.no_grad():  # the stage scores paths under no_grad too
        p_through, p_beside = _collision_score(fm, through), _collision_score(fm, beside)
    # Measured: 0.55 against 0.02. The bound leaves room for other platforms' float noise.
    assert p_through > max(0.25, 5 * p_beside), (p_through, p_beside)
