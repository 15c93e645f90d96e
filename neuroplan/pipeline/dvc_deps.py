"""Each ``dvc.yaml`` stage's code deps against its stage script's import closure (``neuroplan deps``).

A stage's code deps are the entries of its ``deps:`` under :data:`~neuroplan.pipeline.code_deps.CODE_ROOTS`;
every other entry (data, reference files, ``${paths...}``) is left as written. ``--write`` rewrites
only those lines, in place of the first one, so comments, order and every other line of the file stay
as they are (a YAML round trip would drop the comments). Stages whose command runs no
``stages/*.py`` script are left alone.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

import yaml

from neuroplan.errors import ConfigError
from neuroplan.pipeline.code_deps import code_deps, is_code_dep

DVC_YAML = "dvc.yaml"
_SCRIPT = re.compile(r"\bpython\s+(stages/\S+\.py)")
_STAGE = re.compile(r"^  ([A-Za-z_][\w-]*):\s*(#.*)?$")  # a key under `stages:`
_ITEM = re.compile(r"^(\s*)- (.+?)\s*$")
_LIST_LINE = re.compile(r"^(\s*)(- |#)")  # an item or a comment inside a list


@dataclass(frozen=True)
class StageDeps:
    """One stage's code deps: as declared in dvc.yaml and as its script's imports require."""

    stage: str
    declared: tuple[str, ...]
    wanted: tuple[str, ...]

    @property
    def missing(self) -> list[str]:
        return sorted(set(self.wanted) - set(self.declared))

    @property
    def extra(self) -> list[str]:
        return sorted(set(self.declared) - set(self.wanted))

    def message(self) -> str:
        """One line naming what differs, e.g. ``transitions: missing a.py; extra neuroplan/planning``."""
        parts = [f"{k} {', '.join(v)}" for k, v in (("missing", self.missing), ("extra", self.extra)) if v]
        return f"dvc.yaml stage {self.stage!r}: " + "; ".join(parts)


def _stages(text: str, path: Path) -> dict:
    try:
        stages = (yaml.safe_load(text) or {}).get("stages")
    except yaml.YAMLError as exc:
        raise ConfigError(f"{path}: not valid YAML ({str(exc).splitlines()[0]})") from None
    if not isinstance(stages, dict):
        raise ConfigError(f"{path}: no `stages:` mapping")
    return stages


def stage_deps(root: Path, text: str | None = None) -> list[StageDeps]:
    """Declared and wanted code deps of every stage of ``root/dvc.yaml`` (or of ``text``, its
    would-be content) that runs a stage script (a ``foreach`` stage: its ``do`` template), in file
    order."""
    root = Path(root)
    path = root / DVC_YAML
    if text is None:
        if not path.is_file():
            raise ConfigError(f"{path}: not found; run `neuroplan deps` in the project folder")
        text = path.read_text(encoding="utf-8")
    out = []
    for name, stage in _stages(text, path).items():
        body = stage.get("do", stage) if isinstance(stage, dict) else {}
        found = _SCRIPT.search(str(body.get("cmd", "")))
        if found is None:
            continue
        if not (root / found.group(1)).is_file():
            raise ConfigError(f"{path}: stage {name!r} runs {found.group(1)}, which does not exist")
        declared = tuple(str(d) for d in body.get("deps") or [] if is_code_dep(str(d)))
        out.append(StageDeps(name, declared, tuple(code_deps(root, root / found.group(1)))))
    return out


def _rewrite(lines: list[str], wanted: dict[str, tuple[str, ...]]) -> list[str]:
    """``lines`` of dvc.yaml with each wanted stage's code-dep items replaced by ``wanted[stage]``,
    written where its first code dep was (at the top of its ``deps:`` if it had none)."""
    out: list[str] = []
    stage: str | None = None
    i = 0
    while i < len(lines):
        line = lines[i]
        head = _STAGE.match(line)
        if head:
            stage = head.group(1)
        key = re.match(r"^(\s*)deps:\s*$", line)
        out.append(line)
        i += 1
        if not (key and stage in wanted):
            continue
        items: list[tuple[str, str | None]] = []  # (line, code dep or None) of the list below `deps:`
        indent = key.group(1) + "  "
        while i < len(lines) and (m := _LIST_LINE.match(lines[i])) and len(m.group(1)) > len(key.group(1)):
            item = _ITEM.match(lines[i])
            if item:
                indent = item.group(1)
            value = item.group(2) if item else None
            items.append((lines[i], value if value and is_code_dep(value) else None))
            i += 1
        first = next((k for k, (_, dep) in enumerate(items) if dep), 0)
        code = [f"{indent}- {d}\n" for d in wanted[stage]]
        kept = [(k, ln) for k, (ln, dep) in enumerate(items) if not dep]
        out += [ln for k, ln in kept if k < first] + code + [ln for k, ln in kept if k >= first]
        stage = None  # one deps list per stage
    return out


def write_deps(root: Path) -> list[StageDeps]:
    """Rewrite ``root/dvc.yaml`` so every stage's code deps are its closure; returns the stages that
    changed (the file is left untouched when none did)."""
    from neuroplan.artifacts import write_text

    path = Path(root) / DVC_YAML
    changed = [s for s in stage_deps(root) if s.missing or s.extra]
    if changed:
        lines = path.read_text(encoding="utf-8").splitlines(keepends=True)
        text = "".join(_rewrite(lines, {s.stage: s.wanted for s in changed}))
        left = [s.stage for s in stage_deps(root, text) if s.missing or s.extra]
        if left:
            raise ConfigError(f"{path}: stage {left[0]!r} has no `deps:` list to write into; add one")
        write_text(path, text)
    return changed


__all__ = ["DVC_YAML", "StageDeps", "stage_deps", "write_deps"]
