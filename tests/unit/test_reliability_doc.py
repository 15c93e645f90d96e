"""docs/RELIABILITY.md cannot go stale: every row names tests that exist, and every fault-injection
test has a row."""

from __future__ import annotations

import ast
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
DOC = ROOT / "docs" / "RELIABILITY.md"
FAULTS = ROOT / "tests" / "integration" / "test_faults.py"


def _rows() -> list[list[str]]:
    """Body rows of the table under ``## Fault table``."""
    section = DOC.read_text().split("## Fault table", 1)[1]
    lines = [line for line in section.splitlines() if line.startswith("|")]
    rows = [[c.strip() for c in line.strip().strip("|").split("|")] for line in lines]
    return [r for r in rows[1:] if not all(set(c) <= set(":- ") for c in r)]


def _functions(path: Path) -> set[str]:
    tree = ast.parse(path.read_text())
    return {n.name for n in tree.body if isinstance(n, ast.FunctionDef)}


def test_every_row_is_complete_and_names_existing_tests() -> None:
    rows = _rows()
    assert len(rows) >= 20
    for row in rows:
        assert len(row) == 4 and all(row[:3]), row
        refs = re.findall(r"`(tests/[\w/]+\.py)::(\w+)`", row[3])
        assert refs, f"row names no test: {row[0]}"
        for path, name in refs:
            assert (ROOT / path).is_file(), path
            assert name.startswith("test_") and name in _functions(ROOT / path), f"{path}::{name}"


def test_every_fault_injection_test_has_a_row() -> None:
    named = {name for row in _rows() for name in re.findall(r"test_faults\.py::(\w+)`", row[3])}
    tests = {f for f in _functions(FAULTS) if f.startswith("test_")}
    assert tests <= named, sorted(tests - named)
