"""Interrupted generation resumes: finished shards are kept, damaged/partial ones are redone, and the
result equals an uninterrupted run byte for byte (SPEC §4, §9)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest
from procs import HANG_GUARD_S, alive, children, ray_session_processes, wait_gone

from neuroplan.config import SceneConfig
from neuroplan.data.shards import ShardPlan, part_path, run_shards
from neuroplan.data.transitions import TransitionJob, category_fractions, generate_transition_shard

PROJECT = Path(__file__).resolve().parents[3]


def _plan(job_hash: str = "resume-test") -> ShardPlan:
    job = TransitionJob(SceneConfig(), 40, 10, 1, category_fractions(0.9, 0.8), 0.05)
    return ShardPlan("d2", generate_transition_shard, job, job.n_shards, job_hash, 99)


def _parts(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(folder.glob("part-*.parquet"))}


def _content(folder: Path) -> dict[str, tuple]:
    """Per shard: table without metadata + metadata without the wall-clock plan time (see
    test_data_determinism.py: trajectory shards are otherwise not byte-identical)."""
    import json

    import pyarrow.parquet as pq

    out = {}
    for p in sorted(folder.glob("part-*.parquet")):
        table = pq.read_table(p)
        meta = json.loads(table.schema.metadata[b"neuroplan"])
        meta["stats"].pop("plan_time_s_sum", None)
        out[p.name] = (table.replace_schema_metadata(None).to_pydict(), meta)
    return out


def _ident(path: Path) -> tuple[int, int]:
    st = path.stat()
    return st.st_ino, st.st_mtime_ns


@pytest.fixture(scope="module")
def reference(tmp_path_factory) -> tuple[Path, list[dict]]:
    out = tmp_path_factory.mktemp("uninterrupted")
    return out, run_shards(_plan(), out, workers=1, show_progress=False)


def test_damaged_run_resumes_to_the_uninterrupted_result(reference, tmp_path):
    ref_dir, ref_stats = reference
    plan = _plan()
    run_shards(plan, tmp_path, workers=1, show_progress=False)
    # Damage: shard 1 truncated (looks whole by name), shard 2 deleted, a stray temp file of an
    # interrupted write, a shard beyond the plan, and a stale meta.json.
    p1 = part_path(tmp_path, 1)
    p1.write_bytes(p1.read_bytes()[: p1.stat().st_size // 2])
    part_path(tmp_path, 2).unlink()
    (tmp_path / ".part-00001.parquet.xyz.tmp").write_bytes(b"PAR1 partial")
    (tmp_path / "part-00009.parquet").write_bytes(part_path(tmp_path, 0).read_bytes())
    (tmp_path / "meta.json").write_text("{}")
    kept = {i: _ident(part_path(tmp_path, i)) for i in (0, 3)}

    stats = run_shards(plan, tmp_path, workers=1, show_progress=False)

    assert _parts(tmp_path) == _parts(ref_dir)
    assert stats == ref_stats
    for i, ident in kept.items():
        assert _ident(part_path(tmp_path, i)) == ident, f"finished shard {i} was regenerated"
    assert not list(tmp_path.glob(".*.tmp")) and not list(tmp_path.glob("*.tmp"))
    assert not (tmp_path / "meta.json").exists(), "run_shards drops a stale meta.json (the stage rewrites it)"


def test_shard_from_other_params_is_regenerated(reference, tmp_path):
    ref_dir, _ = reference
    run_shards(_plan("other-params"), tmp_path, workers=1, show_progress=False)
    before = {i: _ident(part_path(tmp_path, i)) for i in range(4)}
    run_shards(_plan(), tmp_path, workers=1, show_progress=False)
    assert _parts(tmp_path) == _parts(ref_dir)
    assert all(_ident(part_path(tmp_path, i)) != before[i] for i in range(4))


def test_complete_rerun_regenerates_nothing(tiny_data, tiny, gen):
    folders = [tiny_data.root / n for n in gen.trajectory_sets]
    before = {p: _ident(p) for f in folders for p in f.glob("part-*.parquet")}
    gen.trajectories(tiny, tiny_data.root)  # finished shards are kept byte for byte (not remade):
    assert {p: _ident(p) for f in folders for p in f.glob("part-*.parquet")} == before
    assert all((f / "meta.json").is_file() for f in folders)


def test_a_larger_dataset_reuses_the_shards_of_a_smaller_one(tiny_data, tiny, gen, tmp_path):
    """Growing D3 (a data-scale curve) generates only the new shards: shard i depends on its index only."""
    import shutil
    from dataclasses import replace

    for name in gen.trajectory_sets:
        shutil.copytree(tiny_data.root / name, tmp_path / name)
    d3 = tmp_path / "d3"
    before = {p.name: _ident(p) for p in d3.glob("part-*.parquet")}
    size = tiny.data.shard_trajectories
    bigger = replace(tiny, data=replace(tiny.data, d3_trajectories=tiny.data.d3_trajectories + size))
    gen.trajectories(bigger, tmp_path)
    after = {p.name: _ident(p) for p in d3.glob("part-*.parquet")}
    assert len(after) == len(before) + 1
    assert {k: after[k] for k in before} == before  # the old shards were not rewritten


_KILLED_RUN = """
import sys
from dataclasses import replace
from pathlib import Path
sys.path.insert(0, {conftest_dir!r})
from conftest import gen_trajectories, tiny_params
gen_trajectories(tiny_params(), Path({root!r}), workers={workers}, executor={executor!r})
"""


@pytest.mark.parametrize(("executor", "workers"), [("local", 1), ("ray", 2)])
def test_sigkilled_generation_resumes_byte_identical(tiny_data, tiny, gen, tmp_path, executor, workers):
    """SIGKILL a real generation process after its first shard, then rerun (locally): nothing
    finished is redone, nothing partial survives, and the datasets equal the uninterrupted fixture
    run. With Ray the killed process is the driver of a local Ray instance."""
    code = textwrap.dedent(_KILLED_RUN).format(
        conftest_dir=str(Path(__file__).parent), root=str(tmp_path), workers=workers, executor=executor
    )
    d3 = tmp_path / "d3"
    proc = subprocess.Popen(
        [sys.executable, "-c", code], cwd=PROJECT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE
    )
    try:
        deadline = time.monotonic() + HANG_GUARD_S
        while not part_path(d3, 0).exists():
            if proc.poll() is not None:
                pytest.fail(f"generation exited early: {proc.stderr.read().decode()[-2000:]}")
            if time.monotonic() > deadline:
                pytest.fail(f"no shard written within {HANG_GUARD_S:g} s")
            time.sleep(0.005)
        os.kill(proc.pid, signal.SIGKILL)
    finally:
        proc.wait(30)
        proc.stderr.close()
    assert proc.returncode == -signal.SIGKILL
    n_shards = len(list((tiny_data.root / "d3").glob("part-*.parquet")))
    finished = sorted(d3.glob("part-*.parquet"))
    assert 1 <= len(finished) < n_shards, "the kill should land mid-run"
    assert not (d3 / "meta.json").exists(), "meta.json must only appear once every shard exists"
    assert not (tmp_path / "tm_test").exists()
    (d3 / ".part-00001.parquet.xyz.tmp").write_bytes(b"partial write")  # as left by a kill mid-write
    kept = {p.name: _ident(p) for p in finished}
    deadline = time.monotonic() + HANG_GUARD_S  # the killed driver's local Ray instance shuts itself down
    while left := ray_session_processes(proc.pid):
        assert time.monotonic() < deadline, f"Ray processes {left} outlived their killed driver"
        time.sleep(0.2)

    gen.trajectories(tiny, tmp_path)

    for name in gen.trajectory_sets:
        assert _content(tmp_path / name) == _content(tiny_data.root / name), name
        assert (tmp_path / name / "meta.json").is_file()
        assert not list((tmp_path / name).glob(".*.tmp"))
    for name, ident in kept.items():
        assert _ident(d3 / name) == ident, f"finished shard {name} was regenerated"


_POOL_RUN = """
from pathlib import Path
from neuroplan.config import SceneConfig
from neuroplan.data.shards import ShardPlan, run_shards
from neuroplan.data.transitions import TransitionJob, category_fractions, generate_transition_shard
# Shards of ~5 s on a fast core (1,500 transitions/s): the kill lands well inside the first one.
job = TransitionJob(SceneConfig(), 16000, 8000, 1, category_fractions(0.9, 0.8), 0.05)
plan = ShardPlan("d2", generate_transition_shard, job, job.n_shards, "orphans", 7)
run_shards(plan, Path({out!r}), workers=2, show_progress=False)
"""


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGKILL])
def test_workers_exit_when_the_parent_is_killed(tmp_path: Path, sig: signal.Signals) -> None:
    """No orphans: a killed parent's pool workers stop within seconds, not after their shard."""
    code = textwrap.dedent(_POOL_RUN).format(out=str(tmp_path))
    proc = subprocess.Popen([sys.executable, "-c", code], cwd=PROJECT, stderr=subprocess.PIPE)
    try:
        deadline = time.monotonic() + 60
        while len(workers := [p for p in children(proc.pid) if alive(p)]) < 2:
            assert proc.poll() is None, proc.stderr.read().decode()[-2000:]
            assert time.monotonic() < deadline, "no worker pool within 60 s"
            time.sleep(0.05)
        time.sleep(2.0)  # the workers are now inside their first shard (5-10 s each)
        os.kill(proc.pid, sig)
    finally:
        proc.wait(30)
        proc.stderr.close()
    assert proc.returncode == -sig
    wait_gone(workers, "workers of the killed parent")
    assert not list(tmp_path.glob("part-*.parquet")), "the kill should land before any shard finished"
