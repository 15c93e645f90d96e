"""How far apart two committed runs' simulator results are, in standard errors (Table 2's c % and m %).

Reads ``reports/metrics/eval/*.json`` at two git revisions of this repository and prints, per
planner (each TM, TM+hybrid, RRT-Connect, interpolation), execution mode and setup, the collision
and reach rates of both runs with their standard errors (sqrt(p (1 - p) / n)) and the difference
in units of the difference's standard error, sqrt(se_a^2 + se_b^2). Between two runs of the same
code and data (another CPU, another seed) ``|z|`` above ~2 is more than the episodes' sampling
noise: the planner itself came out different.

Run: ``.venv/bin/python benchmarks/compare_runs.py REV_A REV_B [--setup obstacle] [--mode cfg]``, or
``--quick`` (``make bench``): the committed run against itself, ``HEAD HEAD`` (every z is 0).
"""

from __future__ import annotations

import argparse
import json
import math
import subprocess
from collections.abc import Iterator

from rich.console import Console
from rich.table import Table

from neuroplan.reporting.obstacle_input import RATES, rate_se  # collision and reach, % of episodes

EVAL_DIR = "reports/metrics/eval"
QUICK = {"rev_a": "HEAD", "rev_b": "HEAD"}  # --quick: every step runs on the committed results


def _files(rev: str) -> list[str]:
    out = subprocess.run(
        ["git", "ls-tree", "--name-only", f"{rev}:{EVAL_DIR}"], capture_output=True, text=True
    )
    if out.returncode != 0:
        raise SystemExit(f"error: no {EVAL_DIR} at revision {rev!r}: {out.stderr.strip()}")
    return sorted(name for name in out.stdout.split() if name.endswith(".json"))


def _load(rev: str, name: str) -> dict:
    text = subprocess.run(
        ["git", "show", f"{rev}:{EVAL_DIR}/{name}"], capture_output=True, text=True, check=True
    )
    return json.loads(text.stdout)


def _cells(metrics: dict, stem: str) -> Iterator[tuple[str, str, str, dict]]:
    """(planner, mode, setup, cell) for every simulator cell of one eval file."""
    if "sim" in metrics:  # one TM's file: its own plans and the hybrid's repairs of them
        groups = {stem: metrics["sim"], f"{stem}+hybrid": (metrics.get("hybrid") or {}).get("sim")}
    else:  # baselines, the unscreened set: one entry per planner
        groups = {name: part.get("sim") for name, part in metrics.items()}
    for planner, sim in groups.items():
        for mode, setups in (sim or {}).items():
            for setup, cell in setups.items():
                yield planner, mode, setup, cell


def _z(a: float, b: float, se: float) -> str:
    if a == b:
        return "0"
    return f"{(b - a) / se:+.1f}" if se > 0 else "inf"


def compare(rev_a: str, rev_b: str, setup: str | None, mode: str | None) -> Table:
    table = Table(title=f"simulator rates, {rev_a} -> {rev_b} (z: difference / its SE)")
    for col in ("planner", "mode", "setup", "n"):
        table.add_column(col)
    for rate in RATES:
        table.add_column(f"{rate} % {rev_a}", justify="right")
        table.add_column(f"{rate} % {rev_b}", justify="right")
        table.add_column(f"z({rate})", justify="right")
    shared = sorted(set(_files(rev_a)) & set(_files(rev_b)))
    for name in shared:
        stem = name.removesuffix(".json")
        old = {(p, m, s): cell for p, m, s, cell in _cells(_load(rev_a, name), stem)}
        for planner, mode_b, setup_b, cell in _cells(_load(rev_b, name), stem):
            before = old.get((planner, mode_b, setup_b))
            if before is None or (setup and setup_b != setup) or (mode and mode_b != mode):
                continue
            n = int(cell["episodes"])
            row = [planner, mode_b, setup_b, str(n)]
            for rate in RATES:
                a, b = float(before[rate]), float(cell[rate])
                se_a, se_b = rate_se(a, int(before["episodes"])), rate_se(b, n)
                row += [f"{a:.1f} ± {se_a:.1f}", f"{b:.1f} ± {se_b:.1f}", _z(a, b, math.hypot(se_a, se_b))]
            table.add_row(*row)
    return table


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("rev_a", nargs="?")
    parser.add_argument("rev_b", nargs="?")
    parser.add_argument("--setup", default=None, help="obstacle, no_obstacle or obstacle_unscreened")
    parser.add_argument("--mode", choices=("cfg", "ee_ik"), default=None)
    parser.add_argument("--quick", action="store_true", help="REV_A and REV_B default to HEAD")
    args = parser.parse_args()
    if args.quick:  # revisions given explicitly still win
        parser.set_defaults(**QUICK)
        args = parser.parse_args()
    if args.rev_b is None:
        parser.error("two revisions are required: REV_A REV_B (or --quick)")
    Console(width=200).print(compare(args.rev_a, args.rev_b, args.setup, args.mode))


if __name__ == "__main__":
    main()
