"""Every script in benchmarks/ runs in its quick mode (what ``make bench`` runs) and prints its table,
so a benchmark cannot rot unseen. Behaviour only: the quick sizes make the numbers meaningless."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
SCRIPTS = sorted((ROOT / "benchmarks").glob("*.py"))
TIMEOUT_S = 600  # a hang fails the test instead of stalling the suite; no wall-clock assertion
PARALLEL = 2  # scripts at once: two cores, each script mostly one

# Per script, a line of the last table it prints, numbers included: the run got to the end.
LAST_ROW = {
    "box_drift": r"^\| sampled \| 2 \| [\d.]+ / [\d.]+ \|$",
    "collision_check": r"^\| \d\.\d{3} \| [\d,]+ / [\d,]+ \| \d+ \| [\d.]+% \| [\d,]+ \|$",
    "compare_runs": r"^│ \S+ +│ (cfg|ee_ik) +│ \w+ +│ +\d+ │ .* +0 │\s*$",  # a run against itself: z = 0
    "doc": r"^\| Planner\.plan \(batched, verify\), per query \| [\d.]+ \| \| \| 2 \|$",  # a record
    "datagen": r"^local, 1 worker\(s\): d3 \+ tm_test: [\d.]+ min on \d+ cores -> (within|OVER) the",
    "datagen_profile": r"^rate: [\d,]+ transitions/s unprofiled, [\d,]+ under cProfile$",
    "expert_spread": r"^\| 1 \| 60 \| [01] \| ",
    "hybrid": r"^\| hybrid / straight line, spheres \+ pybullet \| [\d.]+ \| [\d.]+ \| [\d.]+ \| \d+/1 \|",
    "planner": r"^\| Planner\.plan \(batched, verify\), per query \| [\d.]+ \| \| \| 2 \|$",
    "same_rows": r"^transitions/d2: 2 shards, \d+ rows, same rows$",
    "sim_throughput": r"^sample_setup \(obstacle\) +\d+ +[\d.]+ +\d+$",
    "tm_throughput": r"^small 1x64 +[\d,]+ +[\d.]+ +[\d.]+ \([\d.]+\) +[\d.]+ \([\d.]+\)$",
    "train_throughput": r"^IM paper hidden \[1024\]\*4 +cpu +16 +[\d,]+ +[\d.]+ h$",
}


def _quick(script: Path) -> subprocess.CompletedProcess:
    """``python benchmarks/<script> --quick`` as ``make bench`` runs it: this checkout's package."""
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    return subprocess.run(
        [sys.executable, str(script), "--quick"],
        cwd=ROOT,  # compare_runs.py reads this repository's git history
        env=env,
        capture_output=True,
        text=True,
        timeout=TIMEOUT_S,
    )


@pytest.fixture(scope="module")
def quick_runs() -> dict[str, subprocess.CompletedProcess]:
    """Script stem -> its finished quick run; all scripts, ``PARALLEL`` at a time."""
    with ThreadPoolExecutor(PARALLEL) as pool:
        return dict(zip((s.stem for s in SCRIPTS), pool.map(_quick, SCRIPTS), strict=True))


@pytest.mark.parametrize("name", [s.stem for s in SCRIPTS])
def test_quick_mode_runs_and_prints_its_table(
    quick_runs: dict[str, subprocess.CompletedProcess], name: str
) -> None:
    assert name in LAST_ROW, f"benchmarks/{name}.py: add the row its --quick table must print"
    run = quick_runs[name]
    assert run.returncode == 0, f"benchmarks/{name}.py --quick exited {run.returncode}:\n{run.stderr[-3000:]}"
    assert re.search(LAST_ROW[name], run.stdout, re.MULTILINE), (
        f"benchmarks/{name}.py --quick printed no row matching {LAST_ROW[name]!r}:\n{run.stdout[-3000:]}"
    )
