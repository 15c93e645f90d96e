"""Same params + seed give byte-identical Parquet shards; shard seeds are independent and fixed."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

from neuroplan.data.shards import shard_seed


def _part_bytes(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(folder.glob("part-*.parquet"))}


def test_trajectory_rerun_is_byte_identical(tiny_data, tiny, gen, tmp_path):
    gen.trajectories(tiny, tmp_path)
    for name in gen.trajectory_sets:
        again, first = _part_bytes(tmp_path / name), _part_bytes(tiny_data.root / name)
        assert again.keys() == first.keys() and again, name
        for part in first:
            assert again[part] == first[part], f"{name}/{part} differs between two runs"


def test_parallel_transition_run_equals_serial_byte_for_byte(tiny_data, tiny, gen, tmp_path):
    # Two spawned worker processes vs the fixture's single in-process run.
    metrics = gen.transitions(tiny, tmp_path, workers=2)
    for name in gen.transition_sets:
        again, first = _part_bytes(tmp_path / name), _part_bytes(tiny_data.root / name)
        assert again.keys() == first.keys() and again, name
        for part in first:
            assert again[part] == first[part], f"{name}/{part} differs between a 1- and a 2-worker run"
        # Stats other than timings agree too.
        drop = {"seconds", "transitions_per_s"}
        a = {k: v for k, v in metrics[name].items() if k not in drop}
        b = {k: v for k, v in tiny_data.transition_metrics[name].items() if k not in drop}
        assert a == b


def test_shard_seed_is_deterministic_and_independent():
    a = shard_seed(123, "d1", 0)
    assert np.array_equal(a.generate_state(4), shard_seed(123, "d1", 0).generate_state(4))
    draws = {}
    for base in (123, 124):
        for name in ("d1", "d2", "test", "d3", "tm_test"):
            for index in range(4):
                draws[(base, name, index)] = np.random.default_rng(shard_seed(base, name, index)).random(8)
    # Every (base seed, dataset, shard) gives its own stream.
    flat = {tuple(v) for v in draws.values()}
    assert len(flat) == len(draws)
    # A shard's seed does not depend on how many shards exist or on other shards being drawn first.
    fresh = np.random.default_rng(shard_seed(124, "d2", 3)).random(8)
    assert np.array_equal(fresh, draws[(124, "d2", 3)])
    # Streams of neighbouring shards are uncorrelated (independent SeedSequence children).
    x = np.random.default_rng(shard_seed(7, "d1", 0)).random(20000)
    y = np.random.default_rng(shard_seed(7, "d1", 1)).random(20000)
    assert abs(np.corrcoef(x, y)[0, 1]) < 0.05


def test_shard_content_depends_only_on_its_own_seed(tiny_data, tiny):
    """Shard 1 generated alone equals shard 1 of the full run (no hidden shared RNG state)."""

    from neuroplan.data.trajectories import TrajectoryJob, generate_trajectory_shard

    d = tiny.data
    job = TrajectoryJob(
        tiny.scene, tiny.planner, d.tm_test_trajectories, d.shard_trajectories, 0.5, d.max_states
    )
    table, stats = generate_trajectory_shard(job, 1, shard_seed(d.seed, "tm_test", 1))
    stored = pq.read_table(tiny_data.root / "tm_test" / "part-00001.parquet").replace_schema_metadata(None)
    assert table.equals(stored)
    assert stats["kept"] == stored.num_rows


@pytest.mark.usefixtures("ray_instance")
def test_ray_executor_gives_the_local_shards_byte_for_byte(tiny_data, tiny, gen, tmp_path):
    # One Ray task per shard on a real local Ray instance vs the fixture's in-process run.
    gen.transitions(tiny, tmp_path, workers=2, executor="ray")
    gen.trajectories(tiny, tmp_path, workers=2, executor="ray")
    for name in gen.transition_sets + gen.trajectory_sets:
        again, first = _part_bytes(tmp_path / name), _part_bytes(tiny_data.root / name)
        assert again.keys() == first.keys() and again, name
        for part in first:
            assert again[part] == first[part], f"{name}/{part} differs between the local and the Ray executor"
        assert (tmp_path / name / "meta.json").read_bytes() == (
            tiny_data.root / name / "meta.json"
        ).read_bytes()
