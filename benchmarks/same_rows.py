"""Whether two data folders hold the same rows: the check that a speed-up of the generators is exact.

A shard's bytes include its job hash, which covers the data code, so any edit of that code changes
every file; the rows must not change. For every dataset found in both folders (``transitions/d1``,
``d3/midpoint``, ...) this compares the shards' tables with their metadata stripped, and prints
the first differing row and column of each differing shard.

Run: ``.venv/bin/python benchmarks/same_rows.py NEW_DATA_DIR OLD_DATA_DIR`` (e.g. ``data`` and a copy
of it made before the change); exits 1 if any dataset differs. ``--quick`` (``make bench``) needs no
folders: it makes a tiny D2-style dataset twice with the real generator, under two job hashes (so
every file differs, in its metadata), and compares the two.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq

QUICK_DATASET = Path("transitions") / "d2"  # --quick: where its two folders hold their shards
QUICK_ROWS = 20  # --quick: transitions per shard, two shards per folder


def _table(path: Path) -> pa.Table:
    return pq.read_table(path).replace_schema_metadata(None)


def _first_difference(new: pa.Table, old: pa.Table) -> str:
    """'column row' of the first cell that differs (or the row counts)."""
    if new.num_rows != old.num_rows or new.schema != old.schema:
        return f"{new.num_rows} vs {old.num_rows} rows, schemas equal: {new.schema == old.schema}"
    for name in new.column_names:
        if not new[name].equals(old[name]):
            pairs = zip(new[name].to_pylist(), old[name].to_pylist(), strict=True)
            row = next(i for i, (a, b) in enumerate(pairs) if a != b)
            return f"column {name!r}, row {row}"
    return "metadata only"


def compare(new_dir: Path, old_dir: Path) -> bool:
    """Print one line per dataset; True if every dataset in both folders has the same rows."""
    same = True
    datasets = sorted({p.parent.relative_to(new_dir) for p in new_dir.glob("*/*/part-*.parquet")})
    for ds in datasets:
        new, old = (
            sorted((new_dir / ds).glob("part-*.parquet")),
            sorted((old_dir / ds).glob("part-*.parquet")),
        )
        if not old:
            print(f"{ds}: not in {old_dir}, not compared")
            continue
        if [p.name for p in new] != [p.name for p in old]:
            print(f"{ds}: different shards ({len(new)} vs {len(old)})")
            same = False
            continue
        diffs = [(p.name, _first_difference(_table(p), _table(q))) for p, q in zip(new, old, strict=True)]
        diffs = [(name, why) for name, why in diffs if why != "metadata only"]
        rows = sum(pq.read_metadata(p).num_rows for p in new)
        print(f"{ds}: {len(new)} shards, {rows} rows, " + ("same rows" if not diffs else "DIFFERENT"))
        for name, why in diffs:
            print(f"  {name}: {why}")
        same = same and not diffs
    return same


def quick_folders(tmp: Path) -> tuple[Path, Path]:
    """(new, old): data folders under ``tmp`` holding the same tiny dataset, made twice by the real
    transition generator with the same seed but different job hashes."""
    from neuroplan.config import DataConfig, SceneConfig
    from neuroplan.data.shards import ShardPlan, run_shards
    from neuroplan.data.transitions import TransitionJob, category_fractions, generate_transition_shard

    data = DataConfig()
    mixed = category_fractions(data.obstacle_fraction, data.colliding_fraction)
    job = TransitionJob(SceneConfig(), 2 * QUICK_ROWS, QUICK_ROWS, 1, mixed, data.magnet_fraction)
    new, old = tmp / "new", tmp / "old"
    for folder in (new, old):
        job_hash = f"quick-{folder.name}"
        plan = ShardPlan("d2", generate_transition_shard, job, job.n_shards, job_hash, data.seed)
        run_shards(plan, folder / QUICK_DATASET, workers=1, show_progress=False)
    return new, old


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("new", type=Path, nargs="?")
    ap.add_argument("old", type=Path, nargs="?")
    ap.add_argument("--quick", action="store_true", help="compare two tiny folders it makes itself")
    args = ap.parse_args()
    if args.quick:
        with tempfile.TemporaryDirectory(prefix="neuroplan_same_rows_") as tmp:
            sys.exit(0 if compare(*quick_folders(Path(tmp))) else 1)
    if args.old is None:
        ap.error("two data folders are required: NEW_DATA_DIR OLD_DATA_DIR (or --quick)")
    for folder in (args.new, args.old):
        if not any(folder.glob("*/*/part-*.parquet")):
            sys.exit(f"error: {folder} holds no dataset shards (<kind>/<name>/part-*.parquet)")
    sys.exit(0 if compare(args.new, args.old) else 1)


if __name__ == "__main__":
    main()
