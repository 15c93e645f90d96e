"""Every stage's deps in dvc.yaml cover the code it runs (from the import graph, not by hand)."""

from __future__ import annotations

import re
from pathlib import Path

import pytest
import yaml

from neuroplan.pipeline.code_deps import code_closure, missing_deps

ROOT = Path(__file__).resolve().parents[3]
STAGES = yaml.safe_load((ROOT / "dvc.yaml").read_text())["stages"]


def _stage(name: str) -> tuple[Path, list[str]]:
    """(stage script, declared deps) of a stage; foreach stages use their ``do`` template."""
    body = STAGES[name].get("do", STAGES[name])
    script = re.search(r"python (stages/\S+\.py)", body["cmd"]).group(1)
    return ROOT / script, [str(d) for d in body.get("deps", [])]


@pytest.mark.parametrize("name", sorted(STAGES))
def test_stage_deps_cover_its_imports(name: str) -> None:
    script, deps = _stage(name)
    missing = missing_deps(ROOT, script, deps)
    assert missing == [], f"dvc.yaml stage {name!r}: add to deps: {missing}"


def test_the_closure_follows_lazy_imports(tmp_path: Path) -> None:
    pkg = tmp_path / "neuroplan"
    (pkg / "sub").mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "sub" / "__init__.py").write_text("")
    (pkg / "sub" / "deep.py").write_text("X = 1\n")
    (pkg / "lazy.py").write_text("def f():\n    from neuroplan.sub import deep\n")
    script = tmp_path / "stage.py"
    script.write_text("from neuroplan import lazy\n")
    files = {str(p) for p in code_closure(tmp_path, script)}
    assert files == {
        "stage.py", "neuroplan/__init__.py", "neuroplan/lazy.py", "neuroplan/sub/__init__.py",
        "neuroplan/sub/deep.py",
    }  # fmt: skip
    assert missing_deps(tmp_path, script, ["stage.py", "neuroplan/sub"]) == [
        "neuroplan/__init__.py",
        "neuroplan/lazy.py",
    ]
