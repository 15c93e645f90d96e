"""The package layering (docs/ARCHITECTURE.md): each subpackage imports only the ones below it.

Parsed from the source (every ``import``, function-level ones included), so a lazy import inside a
function cannot hide a cycle.
"""

from __future__ import annotations

import ast
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[2] / "neuroplan"
# Bottom to top. A module may import its own layer and every layer below it.
LAYERS = ("sim", "planning", "data", "models", "training", "evaluation", "inference", "reporting", "pipeline")
BASE = (
    "codec",
    "config",
    "errors",
    "artifacts",
    "seeding",
    "names",
    "executor",
)  # importable from anywhere; import no layer
TOP = {"tracking": "pipeline", "planner": "models", "cli": "cli"}  # top-level modules that sit at a layer
# The package root only re-exports the Planner facade, on first attribute access (neuroplan/__init__.py).
ROOT_EXPORTS = {"neuroplan.planner", "neuroplan"}


def layer_of(module: str) -> int:
    """Rank of ``neuroplan.<module...>``: -1 for the base modules, len(LAYERS) for the CLI."""
    head = module.split(".")[1] if module.count(".") else ""
    if head in BASE or head in ("", "__init__", "__main__"):
        return -1
    head = TOP.get(head, head)
    return LAYERS.index(head) if head in LAYERS else len(LAYERS)


def imports_of(path: Path) -> set[str]:
    """Every ``neuroplan...`` module named by an import statement in ``path``."""
    out: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names if a.name.startswith("neuroplan")}
        elif isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("neuroplan"):
            out.add(node.module)
    return out


def module_name(path: Path) -> str:
    rel = path.relative_to(PACKAGE.parent).with_suffix("")
    return ".".join(rel.parts).removesuffix(".__init__")


def violations() -> list[str]:
    bad = []
    for path in sorted(PACKAGE.rglob("*.py")):
        name = module_name(path)
        own = layer_of(name)
        if name == "neuroplan":
            bad += [f"{name} -> {imp}" for imp in sorted(imports_of(path) - ROOT_EXPORTS)]
            continue
        for imp in sorted(imports_of(path)):
            dep = layer_of(imp)
            if dep > own or (own == -1 and dep != -1):
                bad.append(f"{name} -> {imp}")
    return bad


def test_every_import_goes_down_the_layers() -> None:
    assert violations() == []


def test_the_layering_check_sees_lazy_imports(tmp_path) -> None:
    f = tmp_path / "m.py"
    f.write_text("def f():\n    from neuroplan.training.tm import new_tm\n")
    assert imports_of(f) == {"neuroplan.training.tm"}
    assert layer_of("neuroplan.training.tm") > layer_of("neuroplan.models.tm")
    assert layer_of("neuroplan.codec") == -1 and layer_of("neuroplan.cli") == len(LAYERS)
