"""Whether two data folders hold the same rows: the check that a speed-up of the generators is exact.

A shard's bytes include its job hash, which covers the data code, so any edit of that code changes
every file; the rows must not change. For every dataset found in both folders (``transitions/d1``,
``d3/midpoint``, ...) this compares the shards' tables with their metadata stripped, and prints
the first differing row and column of each differing shard.

Run: ``.venv/bin/python benchmarks/same_rows.py NEW_DATA_DIR OLD_DATA_DIR`` (e.g. ``data`` and a copy
of it made before the change); exits 1 if any dataset differs.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq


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


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("new", type=Path)
    ap.add_argument("old", type=Path)
    args = ap.parse_args()
    for folder in (args.new, args.old):
        if not any(folder.glob("*/*/part-*.parquet")):
            sys.exit(f"error: {folder} holds no dataset shards (<kind>/<name>/part-*.parquet)")
    sys.exit(0 if compare(args.new, args.old) else 1)


if __name__ == "__main__":
    main()
