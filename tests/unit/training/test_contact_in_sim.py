"""The contact head (issue 27) and the distance head (issue 26) trained on real PyBullet distances
localise the box: along one start->goal line, with the box placed so that the line just touches it,
each head scores higher than with the box 3 cm away. Small real data: a few sampled setups, their
own labelled configurations."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import torch

from neuroplan.codec import STATE
from neuroplan.config import ContactConfig, SceneConfig, TrainConfig
from neuroplan.evaluation.fm_signal import _collision_score  # max p along a path, as the diagnosis scores it
from neuroplan.models.distance import DISTANCE_CAP_M, DistanceHead, signed_box_distance
from neuroplan.planning import interpolate
from neuroplan.sim import Scene, Setup, sample_setup
from neuroplan.training.contact import contact_configurations, label_contacts, reliability, train_contact_head
from neuroplan.training.distance import label_distances, train_distance_head

WAYPOINTS = 40
SETUPS = 40
CFG = ContactConfig(
    hidden=[32, 32],
    per_query=120,
    train=TrainConfig(lr=3e-3, epochs=20, batch_size=256, patience=0, val_fraction=0.2),
)
DIST_TRAIN = TrainConfig(lr=3e-3, epochs=10, batch_size=256, patience=0, val_fraction=0.2)
_OX, _TH = STATE["o_xyz"].slice, STATE["theta"].slice


def _min_distance(scene: Scene, setup: Setup, path: np.ndarray, drop: float) -> float:
    """Smallest PyBullet robot-box distance (m) along ``path`` (L, 7) with the box ``drop`` m lower."""
    box = setup.obstacle_xyz - np.array([0.0, 0.0, drop])
    scene.load_setup(dataclasses.replace(setup, obstacle_xyz=box))
    return min(scene.obstacle_distance(q) for q in path)


def _drop_for(scene: Scene, setup: Setup, path: np.ndarray, target: float) -> float:
    """Box drop (m) at which the path's smallest distance is ``target`` (bisection; monotone here)."""
    lo, hi = 0.0, 0.4
    for _ in range(25):
        mid = (lo + hi) / 2
        lo, hi = (mid, hi) if _min_distance(scene, setup, path, mid) < target else (lo, mid)
    return hi


@pytest.fixture(scope="module")
def configurations(scene: Scene) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(s (M, 29), a (M, 8), query (M,)) around the lines of SETUPS sampled obstacle setups."""
    rng = np.random.default_rng(11)
    setups = [sample_setup(scene, rng, with_obstacle=True) for _ in range(SETUPS)]
    s0 = np.stack([scene.load_setup(s) for s in setups])
    sT = np.stack([scene.goal_state(s) for s in setups])
    return contact_configurations(s0, sT, CFG.per_query, scene.cfg.dq_max, seed=3)


@pytest.fixture(scope="module")
def trained(scene: Scene, configurations):
    s, a, q = configurations
    y = label_contacts(scene, s, a, CFG.margin)
    head, summary = train_contact_head(s, a, y, q, CFG, scene.cfg, progress=False, device="cpu")
    return head, summary, y


@pytest.fixture(scope="module")
def distances(scene: Scene, configurations) -> np.ndarray:
    s, a, _ = configurations
    return label_distances(scene, s, a)


@pytest.fixture(scope="module")
def distance_head(scene: Scene, configurations, distances):
    s, a, q = configurations
    return train_distance_head(s, a, distances, q, scene.cfg, DIST_TRAIN, progress=False)


def _touching_line(scene: Scene, seed: int) -> tuple[Setup, np.ndarray]:
    """A fresh setup whose straight line (WAYPOINTS, 7) runs into the box."""
    rng = np.random.default_rng(seed)
    for _ in range(50):
        setup = sample_setup(scene, rng, with_obstacle=True)
        path = interpolate(setup.theta0, setup.theta_goal, n=WAYPOINTS)
        if _min_distance(scene, setup, path, 0.0) < 0:
            return setup, path
    raise AssertionError("no setup with a line through the box in 50 draws")


def _path_scores(scene: Scene, head, setup: Setup, path: np.ndarray) -> dict[str, float]:
    """The head's max p along ``path`` with the box lowered until the path touches it / clears 3 cm."""
    scores = {}
    for name, target in (("touch", 0.0), ("clear_3cm", 0.03)):
        drop = _drop_for(scene, setup, path, target)
        assert abs(_min_distance(scene, setup, path, drop) - target) < 0.002
        s0 = scene.load_setup(dataclasses.replace(setup, obstacle_xyz=setup.obstacle_xyz - [0, 0, drop]))
        states = np.repeat(s0[None], WAYPOINTS, axis=0)
        states[:, _TH] = path
        with torch.no_grad():
            scores[name] = _collision_score(head, states)
    return scores


def test_labels_are_pybullet_distances(scene: Scene) -> None:
    rng = np.random.default_rng(5)
    setup = sample_setup(scene, rng, with_obstacle=True)
    s0 = scene.load_setup(setup)
    s, a, _ = contact_configurations(s0[None], scene.goal_state(setup)[None], 40, scene.cfg.dq_max, seed=1)
    y = label_contacts(scene, s, a, 0.005)
    scene.load_setup(setup)
    theta = s[:, _TH] + np.clip(a[:, :7], -scene.cfg.dq_max, scene.cfg.dq_max)
    exact = np.array([scene.obstacle_distance(t) <= 0.005 for t in theta])
    assert np.array_equal(y, exact)


def test_contact_head_scores_a_touching_path_above_one_3cm_away(scene: Scene, trained) -> None:
    head, _, y = trained
    assert 0.05 < y.mean() < 0.95  # both labels are common in the generated data
    scores = _path_scores(scene, head, *_touching_line(scene, 12))
    assert scores["touch"] > scores["clear_3cm"] + 0.3, scores
    assert scores["clear_3cm"] < 0.5, scores


def test_reliability_curve_counts_every_row(trained) -> None:
    _, summary, _ = trained
    curve = summary["reliability_val"]
    assert sum(b["n"] for b in curve) == summary["n_val"]
    p = np.array([0.05, 0.15, 0.95, 0.96])
    bins = reliability(p, np.array([0, 0, 1, 0]), bins=10)
    assert [b["n"] for b in bins] == [1, 1, 0, 0, 0, 0, 0, 0, 0, 2]
    assert bins[9]["rate"] == 0.5 and np.isnan(bins[5]["rate"])


def test_no_obstacle_rows_never_touch() -> None:
    from neuroplan.models.contact import NO_CONTACT_LOGIT, ContactHead

    head = ContactHead(CFG, SceneConfig())
    s = torch.full((3, 29), -2.0)
    s[:, :7] = 0.1
    assert torch.equal(head.collision_logit(s, torch.zeros(3, 8)), torch.full((3,), NO_CONTACT_LOGIT))


def test_signed_box_distance_is_exact() -> None:
    half = torch.tensor([0.1, 0.2, 0.3])
    pts = torch.tensor([[0.2, 0.0, 0.0], [0.0, 0.0, 0.0], [0.4, 0.6, 0.3], [0.05, 0.15, 0.1]])
    got = signed_box_distance(pts, half)
    want = torch.tensor([0.1, -0.1, 0.5, -0.05])  # outside a face; centre; outside an edge; inside
    assert torch.allclose(got, want, atol=1e-7)


def test_untrained_distance_head_never_overestimates(scene: Scene, configurations, distances) -> None:
    """With the checker's covering spheres (and a soft minimum below the minimum) the untrained head
    is conservative: it never says the robot is farther from the box than PyBullet does (outside the
    box; PyBullet's penetration depths can exceed what a sphere centre inside the box measures)."""
    s, a, _ = configurations
    near = (distances >= 0) & (distances < DISTANCE_CAP_M)
    with torch.no_grad():
        d = DistanceHead(scene.cfg).distance(
            torch.as_tensor(s[near]).float(), torch.as_tensor(a[near]).float()
        )
    assert (d.double().numpy() <= distances[near] + 1e-4).all()


def test_distance_head_fits_pybullet_and_localises(
    scene: Scene, configurations, distances, distance_head
) -> None:
    head, summary = distance_head
    s, a, _ = configurations
    with torch.no_grad():
        d0 = DistanceHead(scene.cfg).distance(torch.as_tensor(s).float(), torch.as_tensor(a).float())
    untrained_mae = float(np.abs(d0.clamp_max(DISTANCE_CAP_M).double().numpy() - distances).mean())
    assert summary["val_mae_m"] < 0.01 < untrained_mae, (summary["val_mae_m"], untrained_mae)
    scores = _path_scores(scene, head, *_touching_line(scene, 12))
    assert scores["touch"] > scores["clear_3cm"] + 0.2, scores


def test_distance_head_gradient_leads_out_of_the_box(scene: Scene, distance_head) -> None:
    """A small step down the gradient of the head's collision logit, at the deepest waypoint of a line
    through the box, takes the robot farther from the box in PyBullet: the term has a direction."""
    head, _ = distance_head
    setup, path = _touching_line(scene, 12)
    s0 = scene.load_setup(setup)
    k = int(np.argmin([scene.obstacle_distance(q) for q in path]))
    state = torch.as_tensor(s0).float().clone()
    state[_TH] = torch.as_tensor(path[k]).float()
    state.requires_grad_(True)
    head.collision_logit(state[None], torch.zeros(1, 8)).sum().backward()
    g = state.grad[_TH].double().numpy()
    moved = path[k] - 0.02 * g / np.linalg.norm(g)  # 0.02 rad down the gradient
    assert scene.obstacle_distance(moved) > scene.obstacle_distance(path[k]) + 0.005


def test_distance_costs_soft_and_hinge() -> None:
    """The two collision costs as functions of the predicted distance (the head's FK bypassed):
    soft is one half at BAND_M; hinge is ~0 beyond the clearance and linear inside it."""
    from neuroplan.models.distance import BAND_M, CLEAR_M, HINGE_DEPTH_M

    d = torch.tensor([BAND_M, CLEAR_M + 0.02, CLEAR_M - 0.01, CLEAR_M - 0.03, CLEAR_M - 0.07])

    class Fixed(DistanceHead):
        def distance(self, s: torch.Tensor, a: torch.Tensor) -> torch.Tensor:
            return d + 0.0 * (s[..., 0] + a[..., 0])

    s = torch.zeros(len(d), 29)  # an obstacle pose of zeros is a real pose, not the sentinel
    soft = torch.sigmoid(Fixed(SceneConfig(), "soft").collision_logit(s, torch.zeros(len(d), 8)))
    assert abs(float(soft[0]) - 0.5) < 1e-6 and bool((soft[1:].diff() > 0).all())
    hinge = torch.sigmoid(Fixed(SceneConfig(), "hinge").collision_logit(s, torch.zeros(len(d), 8)))
    want = ((CLEAR_M - d) / HINGE_DEPTH_M).clamp_min(0)
    assert float(hinge[:2].max()) < 1e-5
    assert torch.allclose(hinge[2:], want[2:], atol=1e-6)
