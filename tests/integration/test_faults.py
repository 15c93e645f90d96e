"""Fault injection on the tiny profile, with real DVC, PyBullet, Parquet and MLflow (issue 14).

Each test injects one fault into a shared finished project, checks what the user sees and what is
kept, and leaves the project as it found it (``dvc status`` clean), so the order of the tests does not
matter: the whole tiny pipeline (``tiny_project``) where the fault is about which stages go stale,
the data and FM/IM stages only (``data_project``, built in the other test worker) where it is about
shards, the tracking store or a killed generation. docs/RELIABILITY.md lists these cases;
tests/unit/test_reliability_doc.py checks that every row names a test that exists here or in the
unit tests.
"""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml
from dvc_project import BIN, TinyProject
from procs import alive, children, wait_gone

from neuroplan.pipeline.dvc_deps import pipeline_stages

pytestmark = pytest.mark.slow

UP_TO_DATE = "Data and pipelines are up to date."
TRANSITION_SETS = ("d1", "d2", "test")
DEAD_STORE = "http://127.0.0.1:9"  # the discard port: nothing listens there


def _files(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir()) if p.is_file()}


def _snapshot(p: TinyProject, rel: tuple[str, ...]) -> dict[str, dict[str, bytes]]:
    return {r: _files(p.dir / r) for r in rel}


def _transitions(p: TinyProject) -> dict[str, dict[str, bytes]]:
    return _snapshot(p, tuple(f"data/transitions/{n}" for n in TRANSITION_SETS))


def _assert_clean(p: TinyProject) -> None:
    status = p.status()
    assert UP_TO_DATE in status, status


def _flip_inside(path: Path) -> None:
    data = bytearray(path.read_bytes())
    mid = len(data) // 2
    data[mid : mid + 8] = bytes(b ^ 0xFF for b in data[mid : mid + 8])
    path.write_bytes(bytes(data))


def _error_lines(output: str) -> list[str]:
    return [line for line in output.splitlines() if line.startswith("error:")]


def _report(case: str, **measured) -> None:
    """One line per case with the measured outcome (collected for docs/RELIABILITY.md)."""
    print(f"\nFAULT {case}: " + ", ".join(f"{k}={v}" for k, v in measured.items()))


# ------------------------------------------------------------------ identical work, nothing stale


def test_rerun_of_a_finished_stage_leaves_nothing_stale(data_project: TinyProject) -> None:
    p = data_project
    _assert_clean(p)
    before = _transitions(p)
    r = p.dvc("repro", "-f", "-s", "transitions")
    assert r.returncode == 0, r.output[-3000:]
    assert r.ran == ["transitions"]
    status = p.status()
    assert UP_TO_DATE in status, status  # before issue 14: 26 stages changed
    assert _transitions(p) == before  # shards and meta.json byte-identical
    _report("rerun_finished_stage", seconds=f"{r.seconds:.0f}", stale_after=0)


def test_unused_param_change_does_not_rerun_transitions(tiny_project: TinyProject) -> None:
    p = tiny_project
    original = (p.dir / "params.yaml").read_bytes()
    params = yaml.safe_load(original)
    params["data"]["d3_trajectories"] += 4  # a D3-size experiment
    (p.dir / "params.yaml").write_text(yaml.safe_dump(params, sort_keys=False))
    try:
        stale = p.stale()
    finally:
        (p.dir / "params.yaml").write_bytes(original)
    assert {"trajectories@midpoint", "trajectories@anywhere"} <= stale
    assert not stale & {"transitions", "train_fm", "train_im", "evaluate_fm_im"}, sorted(stale)
    _assert_clean(p)
    _report("d3_size_change", stale=len(stale), transitions_stale=False)


def test_touch_and_bytecode_leave_nothing_stale(tiny_project: TinyProject) -> None:
    # A checkout or `touch` changes every mtime, and `make bytecode` rewrites every .pyc (which
    # records its source's mtime): the same code, so nothing may rerun (before issue 25: 40 stages).
    p = tiny_project
    sources = [*(p.dir / "neuroplan").rglob("*.py"), *(p.dir / "stages").rglob("*.py")]
    for path in sources:
        os.utime(path)
    out = p.run(sys.executable, "-m", "compileall", "-q", "-f", "neuroplan", "stages")
    assert out.returncode == 0, out.stderr
    assert any((p.dir / "neuroplan" / "__pycache__").glob("*.pyc"))
    _assert_clean(p)
    _report("touch_and_bytecode", files=len(sources), stale_after=0)


def _stale_after_edit(p: TinyProject, rel: str) -> set[str]:
    """Stages ``dvc status`` shows after a docstring-only edit of ``rel`` (then undone)."""
    path = p.dir / rel
    original = path.read_bytes()
    path.write_text(original.decode().replace('"""', '"""An edited docstring. ', 1))
    try:
        return p.stale()
    finally:
        path.write_bytes(original)


def test_a_code_edit_reruns_only_the_stages_that_import_it(tiny_project: TinyProject) -> None:
    p = tiny_project
    hybrid = "neuroplan/planning/hybrid.py"
    stages = pipeline_stages(p.dir)
    importers = {n for n, (_, s) in stages.items() if hybrid in s.get("do", s).get("deps", [])}
    stale = _stale_after_edit(p, hybrid)
    assert {s.split("@")[0] for s in stale} == importers, sorted(stale)
    assert not stale & {"transitions", "trajectories"}
    assert _stale_after_edit(p, "neuroplan/tracking.py") == set()  # logging only: no stage reruns
    _assert_clean(p)
    _report("code_edit", hybrid_stale=len(stale), tracking_stale=0)


# ------------------------------------------------------------------ damaged and missing shards


def test_flipped_bytes_are_caught_and_regenerated(data_project: TinyProject) -> None:
    p = data_project
    before = _transitions(p)
    part = p.dir / "data/transitions/d1/part-00001.parquet"
    _flip_inside(part)
    seen = p.run(str(BIN / "neuroplan"), "inspect", "data/transitions/d1")
    assert seen.returncode == 1 and len(_error_lines(seen.stderr)) == 1, seen.stderr
    assert "Traceback" not in seen.stderr
    r = p.repro()
    assert r.returncode == 0, r.output[-3000:]
    assert r.ran == ["transitions"], r.ran  # regenerated bytes equal the old ones: nothing downstream
    assert _transitions(p) == before
    _assert_clean(p)
    _report(
        "flipped_shard", inspect=_error_lines(seen.stderr)[0][:90], rerun=r.ran, seconds=f"{r.seconds:.0f}"
    )


def test_deleted_shard_is_caught_by_readers_and_inspect(data_project: TinyProject, tmp_path: Path) -> None:
    p = data_project
    before = _transitions(p)
    (p.dir / "data/transitions/d2/part-00000.parquet").unlink()
    seen = p.run(str(BIN / "neuroplan"), "inspect", "data/transitions/d2")
    assert seen.returncode == 1, seen.stdout
    assert "part-00000.parquet missing" in seen.stderr and len(_error_lines(seen.stderr)) == 1
    # The training stage's reader refuses the half dataset (before: it trained on 200 of 400).
    train = p.run(
        sys.executable, "stages/train_model.py", "--kind", "im", "--data", "data/transitions/d2",
        "--out", str(tmp_path / "im"), "--metrics", str(tmp_path / "im.json"),
        "--history", str(tmp_path / "im.csv"),
    )  # fmt: skip
    assert train.returncode == 1 and "part-00000.parquet missing" in train.stderr, train.stderr[-2000:]
    assert not (tmp_path / "im").exists()
    r = p.repro()
    assert r.returncode == 0, r.output[-3000:]
    assert r.ran == ["transitions"], r.ran
    assert _transitions(p) == before
    _assert_clean(p)
    _report("deleted_shard", inspect=_error_lines(seen.stderr)[0][:90], train_exit=train.returncode)


# ------------------------------------------------------------------ killed generation

KILL_POINTS = {
    "first_shard": "d1/part-00000.parquet",  # inside the first dataset
    "between_datasets": "d1/meta.json",  # D1 done, D2 under way
    "last_dataset": "d2/meta.json",  # D1 and D2 done, the test set under way
}


def _stage_cmd(params: Path, root: Path) -> list[str]:
    return [
        sys.executable, "stages/transitions.py", "--params", str(params),
        "--d1", str(root / "d1"), "--d2", str(root / "d2"), "--test", str(root / "test"),
        "--metrics", str(root / "transitions.json"),
    ]  # fmt: skip


@pytest.mark.parametrize("point", sorted(KILL_POINTS))
def test_killed_generation_resumes_byte_identical(
    data_project: TinyProject, tmp_path: Path, point: str
) -> None:
    p = data_project
    params = yaml.safe_load((p.dir / "params.yaml").read_text())
    params["tracking"]["enabled"] = False  # tracking is not under test here
    params_path = tmp_path / "params.yaml"
    params_path.write_text(yaml.safe_dump(params, sort_keys=False))
    root = tmp_path / "gen"
    proc = subprocess.Popen(
        _stage_cmd(params_path, root), cwd=p.dir, env=p.env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE
    )
    workers: list[int] = []
    try:
        deadline = time.monotonic() + 300
        while not (root / KILL_POINTS[point]).exists():
            assert proc.poll() is None, proc.stderr.read().decode()[-2000:]
            assert time.monotonic() < deadline, f"{KILL_POINTS[point]} not written within 300 s"
            workers = [c for c in children(proc.pid) if alive(c)] or workers
            time.sleep(0.005)
        workers = [c for c in children(proc.pid) if alive(c)] or workers
        assert proc.poll() is None, "generation finished before the kill point was seen"
        os.kill(proc.pid, signal.SIGKILL)
    finally:
        proc.wait(30)
        proc.stderr.close()
    assert proc.returncode == -signal.SIGKILL
    wait_gone(workers, "workers of the killed parent")
    kept = {f: f.stat().st_mtime_ns for f in root.glob("*/part-*.parquet")}

    resumed = subprocess.run(
        _stage_cmd(params_path, root), cwd=p.dir, env=p.env, capture_output=True, text=True, timeout=600
    )
    assert resumed.returncode == 0, resumed.stderr[-3000:]
    for n in TRANSITION_SETS:
        assert _files(root / n) == _files(p.dir / "data/transitions" / n), n
    assert (root / "transitions.json").read_bytes() == (
        p.dir / "reports/metrics/transitions.json"
    ).read_bytes()
    redone = [f.name for f, t in kept.items() if f.stat().st_mtime_ns != t]
    assert not redone, f"finished shards regenerated: {redone}"
    _report(f"kill_{point}", shards_kept=len(kept), orphans=0, identical=True)


# ------------------------------------------------------------------ unreachable tracking store


def test_unreachable_store_fails_fast_and_loses_nothing(data_project: TinyProject) -> None:
    p = data_project
    uncached = ("reports/fm_im", "reports/metrics")
    before = _snapshot(p, uncached)
    model_before = _files(p.dir / "data/models/fm")

    # 1. The stage itself (plain `dvc repro`): one error line in seconds; uncached outputs kept.
    r = p.dvc("repro", "-f", "-s", "evaluate_fm_im", MLFLOW_TRACKING_URI=DEAD_STORE)
    assert r.returncode != 0
    errors = _error_lines(r.output)
    assert len(errors) == 1 and "unreachable" in errors[0] and "tracking.enabled: false" in errors[0], (
        r.output
    )
    assert "Traceback" not in r.output
    # Bounded tries, said in the message (before: 256 s of MLflow's own retries); no clock asserted.
    assert re.search(r"\d+ tries, [\d.]+ s timeout", errors[0]), errors[0]
    assert _snapshot(p, uncached) == before  # before: reports/metrics/fm_im.json gone

    # 2. `neuroplan repro` (what `make repro` runs) checks before DVC touches anything.
    n = p.timed(str(BIN / "neuroplan"), "repro", "train_fm", MLFLOW_TRACKING_URI=DEAD_STORE)
    assert n.returncode == 1, n.output
    assert len(_error_lines(n.output)) == 1 and "Running stage" not in n.output
    assert _files(p.dir / "data/models/fm") == model_before

    # 3. A cached output that plain `dvc repro -f` removed before the failing stage is in the cache.
    c = p.dvc("repro", "-f", "-s", "train_fm", MLFLOW_TRACKING_URI=DEAD_STORE)
    assert c.returncode != 0 and len(_error_lines(c.output)) == 1, c.output[-2000:]
    restored = p.dvc("checkout", "data/models/fm")
    assert restored.returncode == 0, restored.output
    assert _files(p.dir / "data/models/fm") == model_before
    _assert_clean(p)
    _report(
        "unreachable_store",
        stage_seconds=f"{r.seconds:.1f}",
        neuroplan_repro_seconds=f"{n.seconds:.1f}",
        uncached_kept=True,
        error=errors[0][:100],
    )
