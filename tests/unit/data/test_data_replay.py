"""Recorded data replay in the simulator: expert trajectories are collision-free, end attached and
reproduce their states; every transition's collision label holds on replay (SPEC §4)."""

from __future__ import annotations

import numpy as np
import pytest

from neuroplan.data.schema import read_theta_goal
from neuroplan.data.tables import COLLIDING, NO_OBSTACLE
from neuroplan.sim import Scene, Setup

# Replay is exact up to floating-point noise: the cube quaternion the state reports is PyBullet's
# re-normalised copy, and re-placing it re-normalises again (last-ulp changes). Measured on the
# tiny data: <= 1e-13 everywhere.
ATOL = 1e-9


def _rows(table) -> dict[str, np.ndarray]:
    out = {}
    for name in table.column_names:
        col = table[name].combine_chunks()
        if name in ("s", "s_next", "a", "a_real"):
            out[name] = np.asarray(col.flatten()).reshape(len(col), -1)
        else:
            out[name] = col.to_numpy(zero_copy_only=False)
    return out


def _load_from_state(scene: Scene, s: np.ndarray) -> np.ndarray:
    # Transitions do not store theta_goal; loading a setup does not use it.
    return scene.load_setup(Setup.from_state(s, s[:7]))


def _check_step(res, rows: dict, k: int, where: str) -> None:
    assert res.collided == rows["collided"][k], f"{where}: collided label not reproduced"
    assert res.table_contact == rows["table_contact"][k], f"{where}: table_contact not reproduced"
    assert res.self_collision == rows["self_collision"][k], f"{where}: self_collision not reproduced"
    np.testing.assert_allclose(res.state, rows["s_next"][k], rtol=0, atol=ATOL, err_msg=where)
    np.testing.assert_allclose(res.realised_dtheta, rows["a_real"][k], rtol=0, atol=ATOL, err_msg=where)


def _replay_trajectory(
    scene: Scene, states: np.ndarray, actions: np.ndarray, theta_goal: np.ndarray, where: str
):
    """Replay one expert run; asserts it is collision-free and ends attached; (L, 29) states."""
    replayed = [scene.load_setup(Setup.from_state(states[0], theta_goal))]
    for t, a in enumerate(actions):
        res = scene.step(a[:7], a[7])
        assert not res.collided, f"{where} step {t}: expert touches the obstacle"
        assert not res.self_collision and not res.table_contact, f"{where} step {t}"
        replayed.append(res.state)
    assert scene.attached and scene.magnet_on, f"{where}: cube not attached at the end"
    return np.array(replayed)


@pytest.fixture(scope="module")
def fresh_replays(trajectories, tiny_data, tiny) -> dict[str, list[np.ndarray]]:
    """Every expert trajectory replayed in its own fresh Scene."""
    out = {}
    for name, tr in trajectories.items():
        theta_goal = read_theta_goal(tiny_data.root / name)
        out[name] = []
        for i in range(len(tr)):
            with Scene(tiny.scene) as scene:
                out[name].append(
                    _replay_trajectory(scene, tr.states[i], tr.actions[i], theta_goal[i], f"{name}[{i}]")
                )
    return out


def test_expert_trajectories_replay_collision_free_and_attached_in_a_fresh_scene(fresh_replays, trajectories):
    for name, replays in fresh_replays.items():
        for i, replayed in enumerate(replays):
            # Physically the same run; a shard's Scene also ran rejected attempts, which leaves
            # PyBullet state behind that load_setup does not clear (agreement ~1e-3, not bit-exact).
            np.testing.assert_allclose(
                replayed, trajectories[name].states[i], rtol=0, atol=1e-2, err_msg=f"{name}[{i}]"
            )


@pytest.mark.parametrize("name", ["d2", "test"])
def test_single_step_transitions_replay_with_the_same_labels(raw_tables, tiny, name):
    """D2 and the FM/IM test set: one transition per setup, robot at rest at s: replay it."""
    rows = _rows(raw_tables[name])
    n = len(rows["s"])
    with Scene(tiny.scene) as scene:
        for k in range(n):
            s0 = _load_from_state(scene, rows["s"][k])
            np.testing.assert_allclose(s0, rows["s"][k], rtol=0, atol=ATOL)
            a = rows["a"][k]
            res = scene.step(a[:7], a[7])
            _check_step(res, rows, k, f"{name}[{k}]")
            if rows["category"][k] == COLLIDING:
                assert res.collided
            elif rows["category"][k] != NO_OBSTACLE:
                assert not res.collided


def test_d1_episodes_replay_in_order_with_the_same_labels(raw_tables, tiny):
    """D1 rows carry joint velocities of earlier steps, so replay whole episodes from their start.

    A step whose category quota was already full is not recorded; an episode is replayed up to its
    first gap (its actions are unknown beyond it).
    """
    rows = _rows(raw_tables["d1"])
    sid, step = rows["setup_id"], rows["step"]
    starts = np.flatnonzero(np.r_[True, sid[1:] != sid[:-1]])
    ends = np.r_[starts[1:], len(sid)]
    replayed = colliding = episodes = 0
    with Scene(tiny.scene) as scene:
        for lo, hi in zip(starts, ends, strict=True):
            if step[lo] != 0:
                continue
            episodes += 1
            _load_from_state(scene, rows["s"][lo])
            for k in range(lo, hi):
                if step[k] != k - lo:
                    break
                np.testing.assert_allclose(scene.state(), rows["s"][k], rtol=0, atol=ATOL)
                a = rows["a"][k]
                _check_step(scene.step(a[:7], a[7]), rows, k, f"d1[{k}] (setup {sid[k]} step {step[k]})")
                replayed += 1
                colliding += rows["category"][k] == COLLIDING
    assert episodes >= 0.7 * len(starts), "most D1 episodes are recorded from their first step"
    assert replayed >= 0.7 * len(sid) and colliding > 0.5 * replayed


def test_rollouts_do_not_depend_on_an_earlier_attachment(raw_tables, trajectories, tiny_data, tiny):
    rows = _rows(raw_tables["d1"])
    sid, step = rows["setup_id"], rows["step"]
    starts = [i for i in np.flatnonzero(np.r_[True, sid[1:] != sid[:-1]]) if step[i] == 0]
    episodes = [i for i in starts if rows["category"][i] == COLLIDING][:25]
    assert episodes

    def rollout(scene: Scene, lo: int) -> np.ndarray:
        _load_from_state(scene, rows["s"][lo])
        out = []
        for k in range(lo, lo + tiny.data.d1_steps_per_setup):
            if k >= len(sid) or sid[k] != sid[lo]:
                break
            out.append(scene.step(rows["a"][k][:7], rows["a"][k][7]).state)
        return np.array(out)

    with Scene(tiny.scene) as fresh:
        reference = [rollout(fresh, lo) for lo in episodes]
    tr = trajectories["d3"]
    with Scene(tiny.scene) as used:
        # Attach and release the cube once (an expert run, then the next setup's load_setup).
        used.load_setup(Setup.from_state(tr.states[0][0], read_theta_goal(tiny_data.root / "d3")[0]))
        for a in tr.actions[0]:
            used.step(a[:7], a[7])
        assert used.attached
        after = [rollout(used, lo) for lo in episodes]
    worst = max(np.abs(x - y).max() for x, y in zip(after, reference, strict=True))
    assert worst <= ATOL, f"rollouts after an attachment differ from a fresh scene's by {worst:.2e}"
