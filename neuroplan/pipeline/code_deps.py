"""The code a stage runs, from the import graph: what its ``deps:`` in ``dvc.yaml`` must cover.

Starting from a stage script, every ``neuroplan`` module it imports is followed transitively (the
imports inside functions too: the stage code imports lazily), parsed with :mod:`ast`, nothing is
executed. :func:`missing_deps` compares that closure with a stage's declared deps (files, or folders
covering every file below them), so a test fails the moment a stage starts importing a module its
deps do not list, and DVC can never hold a stale result for edited code.
"""

from __future__ import annotations

import ast
from pathlib import Path


def _module_file(root: Path, module: str) -> Path | None:
    """``neuroplan.a.b`` -> ``root/neuroplan/a/b.py`` or ``.../b/__init__.py`` (None if neither)."""
    base = root.joinpath(*module.split("."))
    for path in (base.with_suffix(".py"), base / "__init__.py"):
        if path.is_file():
            return path
    return None


def _imported_modules(path: Path) -> set[str]:
    """Every ``neuroplan...`` module an import statement of ``path`` names, ``from X import y``
    contributing ``X.y`` as well (y may be a submodule)."""
    out: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names if a.name.split(".")[0] == "neuroplan"}
        elif isinstance(node, ast.ImportFrom) and node.module and node.module.split(".")[0] == "neuroplan":
            out.add(node.module)
            out |= {f"{node.module}.{a.name}" for a in node.names}
    return out


def code_closure(root: Path, script: Path) -> set[Path]:
    """Files (relative to ``root``) of ``script`` and every ``neuroplan`` module it reaches."""
    root = Path(root).resolve()
    todo, seen = [Path(script).resolve()], set()
    while todo:
        path = todo.pop()
        if path in seen:
            continue
        seen.add(path)
        for module in _imported_modules(path):
            parts = module.split(".")
            # Importing a.b.c runs a/__init__, a/b/__init__ too -- but not the root package's
            # lazy re-exports (neuroplan/__init__.py imports the Planner only when asked for it).
            for k in range(2 if len(parts) > 1 else 1, len(parts) + 1):
                found = _module_file(root, ".".join(parts[:k]))
                if found is not None and found not in seen:
                    todo.append(found)
    return {p.relative_to(root) for p in seen}


def covered(path: Path, deps: list[str]) -> bool:
    """Whether ``path`` is one of ``deps`` or lies under a folder among them."""
    return any(path == Path(d) or Path(d) in path.parents for d in deps)


def missing_deps(root: Path, script: Path, deps: list[str]) -> list[str]:
    """Files the stage script imports (transitively) that its ``deps`` do not cover, sorted."""
    return sorted(str(p) for p in code_closure(root, script) if not covered(p, deps))


def code_deps(root: Path, script: Path) -> list[str]:
    """The ``deps:`` entries for ``script``'s code: a folder where the stage reaches every module in
    it, single files elsewhere (sorted; what ``neuroplan deps`` prints)."""
    root = Path(root).resolve()
    files = code_closure(root, script)
    out: set[str] = set()
    for f in files:
        folder = f.parent
        whole = (
            folder != Path(".")
            and folder.name != "stages"
            and all(p.relative_to(root) in files for p in (root / folder).rglob("*.py"))
        )
        out.add(str(folder) if whole else str(f))
    # A folder entry makes its files' entries redundant.
    return sorted(d for d in out if not any(Path(o) in Path(d).parents for o in out if o != d))


__all__ = ["code_closure", "code_deps", "covered", "missing_deps"]
