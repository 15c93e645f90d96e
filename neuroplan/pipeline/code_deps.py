"""The code a stage runs, from the import graph: what its ``deps:`` in ``dvc.yaml`` must list.

Starting from a stage script, every ``neuroplan`` module it imports is followed transitively (the
imports inside functions too: the stage code imports lazily; ``TYPE_CHECKING`` imports and module
names given as strings, e.g. to ``importlib.import_module``, count as well), parsed with :mod:`ast`,
nothing is executed. ``neuroplan deps --check`` compares that closure with each stage's declared
code deps and ``neuroplan deps --write`` writes it (:mod:`neuroplan.pipeline.dvc_deps`), so DVC
reruns a stage exactly when a file it runs changed. The same closure keys generated shards
(:func:`closure_hash`).

Modules in :data:`NOT_OUTPUT_RELEVANT` are left out and not followed (docs/DECISIONS.md, "Code deps
leave out what cannot change an output").
"""

from __future__ import annotations

import ast
import functools
import hashlib
import re
from collections.abc import Iterable
from pathlib import Path

from neuroplan.errors import ConfigError

PACKAGE = "neuroplan"
# A dvc.yaml dep under one of these folders is code (a file the closure decides); any other dep is
# data or a reference file and is left as written.
CODE_ROOTS = (PACKAGE, "stages")
# Modules that cannot change what a stage writes, with the test that holds it. They are neither
# listed as deps nor followed: what they import reaches the closure only through other modules.
NOT_OUTPUT_RELEVANT = {
    "neuroplan/tracking.py": "MLflow logging only (tests/unit/pipeline/test_code_deps.py: same "
    "bytes with tracking on and off)",
    "neuroplan/executor.py": "where shards and episodes run, not what they compute "
    "(tests/unit/data/test_data_determinism.py: Ray and local give the same bytes)",
}
_MODULE_NAME = re.compile(rf"{PACKAGE}(\.[A-Za-z_]\w*)+")


def _module_file(root: Path, module: str) -> Path | None:
    """``neuroplan.a.b`` -> ``root/neuroplan/a/b.py`` or ``.../b/__init__.py`` (None if neither)."""
    base = root.joinpath(*module.split("."))
    for path in (base.with_suffix(".py"), base / "__init__.py"):
        if path.is_file():
            return path
    return None


def _absolute(root: Path, path: Path, node: ast.ImportFrom) -> str | None:
    """The module a ``from X import y`` names, relative imports (``from . import y``) resolved."""
    if not node.level:
        return node.module
    package = path.relative_to(root).parent.parts
    if node.level > 1:
        package = package[: len(package) - node.level + 1]
    return ".".join([*package, *([node.module] if node.module else [])])


def _imported_modules(root: Path, path: Path) -> frozenset[str]:
    """Every ``neuroplan...`` module ``path`` imports or names as a string; ``from X import y``
    contributes ``X.y`` as well (y may be a submodule)."""
    stat = path.stat()
    return _parsed_imports(root, path, stat.st_mtime_ns, stat.st_size)


@functools.lru_cache(maxsize=4096)
def _parsed_imports(root: Path, path: Path, mtime_ns: int, size: int) -> frozenset[str]:
    """:func:`_imported_modules` of one version of a file (``neuroplan deps`` parses each file once,
    not once per stage)."""
    del mtime_ns, size  # the cache key: an edited file is parsed again
    try:
        tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    except SyntaxError as exc:
        raise ConfigError(
            f"{path}:{exc.lineno}: not valid Python ({exc.msg}); its imports cannot be read"
        ) from None
    out: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            module = _absolute(root, path, node)
            if module:
                out.add(module)
                out |= {f"{module}.{a.name}" for a in node.names}
        elif isinstance(node, ast.Constant) and _MODULE_NAME.fullmatch(str(node.value)):
            out.add(str(node.value))
    return frozenset(m for m in out if m.split(".")[0] == PACKAGE)


def code_closure(
    root: Path, *scripts: Path, exclude: Iterable[str] = tuple(NOT_OUTPUT_RELEVANT)
) -> set[Path]:
    """Files (relative to ``root``) of ``scripts`` and every ``neuroplan`` module they reach, minus
    ``exclude`` (paths relative to ``root``), which are not followed either."""
    root = Path(root).resolve()
    skip = {root / e for e in exclude}
    todo, seen = [Path(s).resolve() for s in scripts], set()
    while todo:
        path = todo.pop()
        if path in seen:
            continue
        seen.add(path)
        for module in _imported_modules(root, path):
            parts = module.split(".")
            # Importing a.b.c runs a/__init__, a/b/__init__ too -- but not the root package's
            # lazy re-exports (neuroplan/__init__.py imports the Planner only when asked for it).
            for k in range(2 if len(parts) > 1 else 1, len(parts) + 1):
                found = _module_file(root, ".".join(parts[:k]))
                if found is not None and found not in seen and found not in skip:
                    todo.append(found)
    return {p.relative_to(root) for p in seen}


def is_code_dep(dep: str) -> bool:
    """Whether a dvc.yaml dep is a code path (under :data:`CODE_ROOTS`), not data."""
    return Path(dep).parts[:1] in [(r,) for r in CODE_ROOTS]


def code_deps(root: Path, script: Path) -> list[str]:
    """The code ``deps:`` of the stage running ``script``: single ``.py`` files, never folders (a
    folder would rerun the stage for modules it never imports), sorted."""
    return sorted(p.as_posix() for p in code_closure(root, script))


def closure_hash(root: Path, *modules: Path) -> str:
    """Short hash of the closure of ``modules`` (names relative to ``root`` and bytes): it changes
    exactly when a file these modules run changes."""
    root = Path(root).resolve()
    digest = hashlib.sha256()
    for rel in sorted(code_closure(root, *modules)):
        digest.update(f"{rel.as_posix()}\0".encode())
        digest.update((root / rel).read_bytes())
    return digest.hexdigest()[:16]


__all__ = ["CODE_ROOTS", "NOT_OUTPUT_RELEVANT", "closure_hash", "code_closure", "code_deps", "is_code_dep"]
