"""Each pipeline stage's code deps against its stage script's import closure (``neuroplan deps``).

The pipeline is ``dvc.yaml`` plus one ``pipelines/<stage>/dvc.yaml`` per per-variant stage, each
with its own ``dvc.lock`` (DVC rewrites a whole lock file after every stage it runs;
docs/DECISIONS.md); every function here covers all of them (:func:`pipeline_files`). A stage's code
deps are the entries of its ``deps:`` under :data:`~neuroplan.pipeline.code_deps.CODE_ROOTS`; every
other entry (data, reference files, ``${paths...}``) is left as written. ``--write`` rewrites only
those lines, in place of the first one, so comments, order and every other line of the file stay as
they are (a YAML round trip would drop the comments). Stages whose command runs no ``stages/*.py``
script are left alone.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

import yaml

from neuroplan.errors import ConfigError
from neuroplan.pipeline.code_deps import code_deps, is_code_dep

DVC_YAML = "dvc.yaml"
PIPELINES = "pipelines"  # <root>/pipelines/<stage>/dvc.yaml: the per-variant stages
_SCRIPT = re.compile(r"\bpython\s+(stages/\S+\.py)")
_STAGE = re.compile(r"^  ([A-Za-z_][\w-]*):\s*(#.*)?$")  # a key under `stages:`
_ITEM = re.compile(r"^(\s*)- (.+?)\s*$")
_LIST_LINE = re.compile(r"^(\s*)(- |#)")  # an item or a comment inside a list


@dataclass(frozen=True)
class StageDeps:
    """One stage's code deps: as declared in its pipeline file and as its script's imports require."""

    stage: str
    declared: tuple[str, ...]
    wanted: tuple[str, ...]
    file: str = DVC_YAML  # the pipeline file defining the stage, relative to the project

    @property
    def missing(self) -> list[str]:
        return sorted(set(self.wanted) - set(self.declared))

    @property
    def extra(self) -> list[str]:
        return sorted(set(self.declared) - set(self.wanted))

    def message(self) -> str:
        """One line naming what differs, e.g. ``transitions: missing a.py; extra neuroplan/planning``."""
        parts = [f"{k} {', '.join(v)}" for k, v in (("missing", self.missing), ("extra", self.extra)) if v]
        return f"{self.file} stage {self.stage!r}: " + "; ".join(parts)


def _stages(text: str, path: Path) -> dict:
    try:
        stages = (yaml.safe_load(text) or {}).get("stages")
    except yaml.YAMLError as exc:
        raise ConfigError(f"{path}: not valid YAML ({str(exc).splitlines()[0]})") from None
    if not isinstance(stages, dict):
        raise ConfigError(f"{path}: no `stages:` mapping")
    return stages


def pipeline_files(root: Path) -> list[Path]:
    """``root/dvc.yaml`` and every ``root/pipelines/*/dvc.yaml``, in that order (sorted)."""
    root = Path(root)
    path = root / DVC_YAML
    if not path.is_file():
        raise ConfigError(f"{path}: not found; run `neuroplan deps` in the project folder")
    return [path, *sorted((root / PIPELINES).glob(f"*/{DVC_YAML}"))]


def pipeline_stages(root: Path) -> dict[str, tuple[Path, dict]]:
    """Every stage of the pipeline by name: the file that defines it and its definition."""
    out: dict[str, tuple[Path, dict]] = {}
    for path in pipeline_files(root):
        for name, spec in _stages(path.read_text(encoding="utf-8"), path).items():
            if name in out:
                raise ConfigError(f"{path}: stage {name!r} is defined in {out[name][0]} too")
            out[name] = (path, spec)
    return out


def stage_target(root: Path, stage: str) -> str:
    """The ``dvc repro`` target of ``stage`` (``evaluate_tm@TM1``): the name itself for a stage of
    ``dvc.yaml``, ``pipelines/<s>/dvc.yaml:<stage>`` for one in a pipelines file (DVC looks up a bare
    name in ``./dvc.yaml`` only). Left as given when it names its file already or when ``root`` holds
    no pipeline (DVC's own error then says what is wrong)."""
    if ":" in stage or not (Path(root) / DVC_YAML).is_file():
        return stage
    found = pipeline_stages(root).get(stage.split("@")[0])
    if found is None or found[0] == Path(root) / DVC_YAML:
        return stage
    return f"{found[0].relative_to(root).as_posix()}:{stage}"


def _file_stage_deps(root: Path, path: Path, text: str) -> list[StageDeps]:
    """:func:`stage_deps` of one pipeline file, read from ``text``."""
    out = []
    for name, stage in _stages(text, path).items():
        body = stage.get("do", stage) if isinstance(stage, dict) else {}
        found = _SCRIPT.search(str(body.get("cmd", "")))
        if found is None:
            continue
        if not (root / found.group(1)).is_file():
            raise ConfigError(f"{path}: stage {name!r} runs {found.group(1)}, which does not exist")
        declared = tuple(str(d) for d in body.get("deps") or [] if is_code_dep(str(d)))
        file = path.relative_to(root).as_posix()
        out.append(StageDeps(name, declared, tuple(code_deps(root, root / found.group(1))), file))
    return out


def stage_deps(root: Path) -> list[StageDeps]:
    """Declared and wanted code deps of every pipeline stage that runs a stage script (a ``foreach``
    stage: its ``do`` template), file by file (:func:`pipeline_files`), in file order."""
    root = Path(root)
    return [
        s
        for path in pipeline_files(root)
        for s in _file_stage_deps(root, path, path.read_text(encoding="utf-8"))
    ]


def _rewrite(lines: list[str], wanted: dict[str, tuple[str, ...]]) -> list[str]:
    """``lines`` of a pipeline file with each wanted stage's code-dep items replaced by ``wanted[stage]``,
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
    """Rewrite every pipeline file so each stage's code deps are its closure; returns the stages that
    changed. Every file's new text is made and checked before any is written, and a file none of
    whose stages changed is left untouched."""
    from neuroplan.artifacts import write_text

    root = Path(root)
    changed_all: list[StageDeps] = []
    rewritten: list[tuple[Path, str]] = []
    for path in pipeline_files(root):
        text = path.read_text(encoding="utf-8")
        changed = [s for s in _file_stage_deps(root, path, text) if s.missing or s.extra]
        if not changed:
            continue
        new = "".join(_rewrite(text.splitlines(keepends=True), {s.stage: s.wanted for s in changed}))
        left = [s.stage for s in _file_stage_deps(root, path, new) if s.missing or s.extra]
        if left:
            raise ConfigError(f"{path}: stage {left[0]!r} has no `deps:` list to write into; add one")
        rewritten.append((path, new))
        changed_all += changed
    for path, new in rewritten:
        write_text(path, new)
    return changed_all


__all__ = [
    "DVC_YAML",
    "PIPELINES",
    "StageDeps",
    "pipeline_files",
    "pipeline_stages",
    "stage_deps",
    "stage_target",
    "write_deps",
]
