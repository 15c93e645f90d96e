"""Tiny-profile generation of every dataset: counts, columns, dimensions and the SPEC §4 ratios."""

from __future__ import annotations

import json

import numpy as np
import pyarrow.parquet as pq

from neuroplan.artifacts import read_meta
from neuroplan.codec import ACTION_DIM, OBSTACLE_SLICE, STATE, STATE_DIM
from neuroplan.data.schema import SCHEMA_VERSION, TRAJECTORY_SCHEMA, TRANSITION_SCHEMA
from neuroplan.data.tables import COLLIDING, NO_OBSTACLE, NON_COLLIDING
from neuroplan.data.trajectories import CUBE_DISTURB_TOL

MGT = STATE["mgt"].start
G_XYZ = STATE["g_xyz"].slice
TRANSITION_SETS = ("d1", "d2", "test")
TRAJECTORY_SETS = ("d3", "tm_test")


def _sizes(tiny_data) -> dict[str, int]:
    d = tiny_data.data
    return {
        "d1": d.d1_transitions,
        "d2": d.d2_transitions,
        "test": d.test_transitions,
        "d3": d.d3_trajectories,
        "tm_test": d.tm_test_trajectories,
    }


def _obstacle_in_state(s: np.ndarray) -> np.ndarray:
    """(N,) bool: the state's obstacle slots hold a pose, not the -2 sentinel."""
    return ~np.all(s[:, OBSTACLE_SLICE] == -2.0, axis=1)


def test_every_dataset_has_expected_counts_shards_and_meta(tiny_data, raw_tables):
    sizes = _sizes(tiny_data)
    d = tiny_data.data
    shard = {"d1": d.shard_transitions, "d2": d.shard_transitions, "test": d.shard_transitions}
    shard |= {"d3": d.shard_trajectories, "tm_test": d.shard_trajectories}
    for name in TRANSITION_SETS + TRAJECTORY_SETS:
        folder = tiny_data.root / name
        parts = sorted(folder.glob("part-*.parquet"))
        assert len(parts) == -(-sizes[name] // shard[name]), name
        assert [p.name for p in parts] == [f"part-{i:05d}.parquet" for i in range(len(parts))]
        assert not list(folder.glob(".*.tmp")), f"{name}: temp files left behind"
        assert raw_tables[name].num_rows == sizes[name], name
        meta = read_meta(folder)
        assert meta["schema_version"] == SCHEMA_VERSION
        assert meta["seed"] == d.seed and meta["shards"] == len(parts)
        for p in parts:  # every shard carries its own metadata (job hash, index, stats)
            own = json.loads(pq.read_schema(p).metadata[b"neuroplan"])
            # params and generator code: a shard from other code is stale even with the same params
            assert own["job_hash"] == f"{meta['params_hash']}-{meta['code_hash']}"
            assert own["schema_version"] == SCHEMA_VERSION
    for name in TRANSITION_SETS:
        assert raw_tables[name].schema == TRANSITION_SCHEMA
        assert tiny_data.transition_metrics[name]["transitions"] == sizes[name]
    for name in TRAJECTORY_SETS:
        assert raw_tables[name].schema == TRAJECTORY_SCHEMA
        assert tiny_data.trajectory_metrics[name]["trajectories"] == sizes[name]
    assert json.loads((tiny_data.root / "transitions.json").read_text()).keys() == set(TRANSITION_SETS)
    assert json.loads((tiny_data.root / "trajectories.json").read_text()).keys() == set(TRAJECTORY_SETS)


def test_transition_readers_give_right_dims_and_finite_values(transitions, tiny_data):
    for name, t in transitions.items():
        n = _sizes(tiny_data)[name]
        assert len(t) == n
        assert t.s.shape == (n, STATE_DIM) and t.s_next.shape == (n, STATE_DIM)
        assert t.a.shape == (n, ACTION_DIM) and t.a_real.shape == (n, 7)
        assert t.setup_id.shape == (n,) and t.category.shape == (n,)
        for arr in (t.s, t.a, t.a_real, t.s_next):
            assert np.isfinite(arr).all()
        dq = tiny_data.scene.dq_max
        assert np.abs(t.a[:, :7]).max() <= dq + 1e-12, "commanded dtheta exceeds dq_max"
        assert np.isin(t.a[:, 7], (-1.0, 0.0, 1.0)).all()
        assert np.isin(t.s[:, MGT], (0.0, 1.0)).all() and np.isin(t.s_next[:, MGT], (0.0, 1.0)).all()
        # a_real is the realised joint change of the recorded pair.
        np.testing.assert_allclose(t.a_real, t.s_next[:, :7] - t.s[:, :7], atol=1e-12)


def test_transition_ratios_are_exact(raw_tables, tiny_data):
    d = tiny_data.data
    for name in ("d1", "d2"):
        cat = raw_tables[name]["category"].to_numpy()
        n = len(cat)
        counts = np.bincount(cat, minlength=3)
        # 9:1 obstacle:free and 4:1 colliding:non-colliding, exact up to rounding of the quotas.
        assert counts[NO_OBSTACLE] == round(n * (1 - d.obstacle_fraction))
        assert counts[COLLIDING] == round(n * d.obstacle_fraction * d.colliding_fraction)
        assert counts.sum() == n
        obstacle = counts[NON_COLLIDING] + counts[COLLIDING]
        assert abs(obstacle / counts[NO_OBSTACLE] - 9.0) < 0.05
        assert abs(counts[COLLIDING] / counts[NON_COLLIDING] - 4.0) < 0.05
        m = tiny_data.transition_metrics[name]
        assert (m["no_obstacle"], m["non_colliding"], m["colliding"]) == tuple(counts)
    counts = np.bincount(raw_tables["test"]["category"].to_numpy(), minlength=3)
    assert counts.max() - counts.min() <= 1 and counts.sum() == d.test_transitions


def test_transition_labels_agree_with_flags_and_states(raw_tables):
    for name in TRANSITION_SETS:
        t = raw_tables[name]
        cat = t["category"].to_numpy()
        collided = t["collided"].to_numpy(zero_copy_only=False)
        s = np.array(t["s"].combine_chunks().flatten()).reshape(-1, STATE_DIM)
        s_next = np.array(t["s_next"].combine_chunks().flatten()).reshape(-1, STATE_DIM)
        obstacle = _obstacle_in_state(s)
        assert np.array_equal(obstacle, cat != NO_OBSTACLE), f"{name}: category 0 iff no obstacle"
        assert np.array_equal(collided, cat == COLLIDING), f"{name}: colliding iff the step collided"
        # The obstacle is static: its slots never change within a transition.
        assert np.array_equal(s[:, OBSTACLE_SLICE], s_next[:, OBSTACLE_SLICE])


def test_d1_has_consecutive_transitions_per_setup_d2_and_test_one(raw_tables, tiny_data):
    t = raw_tables["d1"]
    sid, step = t["setup_id"].to_numpy(), t["step"].to_numpy()
    s = np.array(t["s"].combine_chunks().flatten()).reshape(-1, STATE_DIM)
    s_next = np.array(t["s_next"].combine_chunks().flatten()).reshape(-1, STATE_DIM)
    _, per_setup = np.unique(sid, return_counts=True)
    assert per_setup.max() == tiny_data.data.d1_steps_per_setup
    assert per_setup.mean() >= 3.0, f"D1 has only {per_setup.mean():.1f} transitions per setup"
    assert step.max() < tiny_data.data.d1_steps_per_setup
    same = sid[1:] == sid[:-1]
    assert np.all(np.diff(sid)[~same] > 0), "setups are stored contiguously in id order"
    assert np.all(np.diff(step)[same] > 0), "steps increase within a setup"
    chained = same & (np.diff(step) == 1)
    assert chained.mean() > 0.5
    # Consecutive steps chain exactly: s_{t+1} of one row is s_t of the next.
    assert np.array_equal(s[1:][chained], s_next[:-1][chained])
    for name in ("d2", "test"):
        sid = raw_tables[name]["setup_id"].to_numpy()
        assert len(np.unique(sid)) == len(sid), f"{name}: one transition per setup"
        assert (raw_tables[name]["step"].to_numpy() == 0).all()


def test_trajectory_datasets_shape_ratios_and_endings(trajectories, raw_tables, tiny_data):
    d = tiny_data.data
    dq = tiny_data.scene.dq_max
    for name, want_obs in (
        ("d3", int(np.floor(d.obstacle_fraction * d.d3_trajectories + 1e-9))),
        ("tm_test", d.tm_test_trajectories // 2),
    ):
        tr = trajectories[name]
        assert int(tr.has_obstacle.sum()) == want_obs, name
        lengths = raw_tables[name]["length"].to_numpy()
        assert np.array_equal(lengths, [len(s) for s in tr.states])
        assert len(np.unique(tr.traj_id)) == len(tr)
        for i in range(len(tr)):
            states, actions = tr.states[i], tr.actions[i]
            assert 3 <= len(states) <= d.max_states
            assert states.shape[1] == STATE_DIM and actions.shape == (len(states) - 1, ACTION_DIM)
            assert bool(tr.has_obstacle[i]) == bool(_obstacle_in_state(states[:1])[0])
            assert np.abs(actions[:, :7]).max() <= dq + 1e-12
            assert np.all(actions[:-1, 7] == 0) and actions[-1, 7] == 1, "magnet on at the last step only"
            assert states[0, MGT] == 0 and states[-1, MGT] == 1
            # The obstacle is static along the trajectory.
            assert np.array_equal(
                states[:, OBSTACLE_SLICE], np.repeat(states[:1, OBSTACLE_SLICE], len(states), 0)
            )
            # The arm never pushed the cube: it lies where the setup put it until the magnet step.
            cube = states[:-1, G_XYZ]
            assert np.linalg.norm(cube - cube[0], axis=1).max() <= CUBE_DISTURB_TOL + 1e-4, f"{name}[{i}]"
    assert d.obstacle_fraction == 0.9  # the D3 quota above is 9:1 (floor over the dataset)
