"""Atomic artifact writing and the per-output-folder ``meta.json`` (SPEC §9)."""

from __future__ import annotations

import errno
import hashlib
import json
import os
import subprocess
import tempfile
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

from neuroplan.errors import ArtifactError

META_NAME = "meta.json"
# Errors of the disk, not of the code: one line naming the file (a traceback helps nobody).
DISK_ERRNOS = frozenset({errno.ENOSPC, errno.EDQUOT, errno.EROFS, errno.EFBIG, errno.EIO})


def disk_error(exc: OSError) -> bool:
    """True for an OSError of the file system (full, read-only, quota, I/O), whoever raised it.

    pyarrow's write errors carry no errno, only the text: "... [errno 28] No space left on device".
    """
    if exc.errno in DISK_ERRNOS:
        return True
    text = str(exc).lower()
    return any(f"errno {e}]" in text for e in DISK_ERRNOS)


def disk_message(exc: OSError, path: Path | None = None) -> str:
    """One line for a disk error: the file, the error's name (e.g. "No space left on device"), the fix."""
    text = str(exc).lower()
    named = [e for e in DISK_ERRNOS if e == exc.errno or f"errno {e}]" in text]
    reason = os.strerror(named[0]) if named else exc.strerror or type(exc).__name__
    where = path or exc.filename
    prefix = f"{where}: " if where else ""
    return f"{prefix}cannot write ({reason}); free space or write elsewhere"


def atomic_write(path: Path, write: Callable[[Path], None]) -> Path:
    """Call ``write(tmp)`` on a temp file beside ``path``, then rename it into place.

    A crash or Ctrl-C mid-write leaves at most a ``*.tmp`` file, never a partial ``path``; a full
    or read-only disk leaves nothing and is a one-line :class:`ArtifactError`.
    """
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp_name = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
        os.close(fd)
        tmp = Path(tmp_name)
        try:
            write(tmp)
            os.chmod(tmp, file_mode(path))
            os.replace(tmp, path)
        finally:
            tmp.unlink(missing_ok=True)
    except OSError as exc:
        if not disk_error(exc):
            raise
        raise ArtifactError(disk_message(exc, path)) from None
    return path


def file_mode(path: Path) -> int:
    """The mode for a file about to replace ``path``: the old file's, else what open() would give.

    mkstemp creates files 0600; every writer that renames a mkstemp file into place chmods it to
    this first, so checkpoints and figures are as readable as any other output.
    """
    path = Path(path)
    return path.stat().st_mode & 0o777 if path.exists() else 0o666 & ~_umask()


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def write_text(path: Path, text: str) -> Path:
    return atomic_write(path, lambda tmp: tmp.write_text(text))


def write_json(path: Path, obj: Any) -> Path:
    return write_text(path, json.dumps(obj, indent=2, sort_keys=True, default=_json_default) + "\n")


def _json_default(obj: Any) -> Any:
    # tolist first: numpy arrays also have .item(), which fails for size != 1.
    if hasattr(obj, "tolist"):
        return obj.tolist()
    if hasattr(obj, "item"):
        return obj.item()
    raise TypeError(f"not JSON serialisable: {type(obj).__name__}")


def git_commit(project_dir: Path | None = None) -> str | None:
    """The current git commit of ``project_dir`` (None outside a repository)."""
    try:
        out = subprocess.run(
            ["git", "rev-parse", "HEAD"],
            cwd=project_dir or Path.cwd(),
            capture_output=True,
            text=True,
            timeout=10,
            check=False,
        )
    except (OSError, subprocess.TimeoutExpired):
        return None
    return out.stdout.strip() or None if out.returncode == 0 else None


def source_hash(paths: Iterable[Path]) -> str:
    """Short hash of the ``*.py`` files under ``paths`` (files or folders), names and bytes.

    Shards record it next to the params hash: a shard made by different generation code is stale
    even when the params match, so a resumed run regenerates it instead of mixing code versions.
    """
    digest = hashlib.sha256()
    for root in sorted(Path(p) for p in paths):
        files = [root] if root.is_file() else sorted(root.rglob("*.py"))
        for f in files:
            digest.update(f"{f.relative_to(root.parent)}\0".encode())
            digest.update(f.read_bytes())
    return digest.hexdigest()[:16]


# Keys of wall-clock figures. They vary from run to run, so they must never reach a DVC output:
# one changed byte in meta.json changes the folder's hash and makes every downstream stage stale.
RUNTIME_KEYS = frozenset({"seconds", "git_commit"})
RUNTIME_SUFFIXES = ("_seconds", "_per_s", "epoch_s", "time_s")


def is_runtime_key(key: str) -> bool:
    """True for a key that names a run-time figure (wall clock, throughput, commit)."""
    return key in RUNTIME_KEYS or key.endswith(RUNTIME_SUFFIXES)


def _runtime_keys(obj: Any, prefix: str = "") -> list[str]:
    if not isinstance(obj, dict):
        return []
    found = []
    for k, v in obj.items():
        name = f"{prefix}{k}"
        found += [name] if is_runtime_key(str(k)) else _runtime_keys(v, f"{name}.")
    return found


def write_meta(out_dir: Path, schema_version: int, params_hash: str, counts: dict, **extra: Any) -> Path:
    """Write ``out_dir/meta.json``: schema version, counts, params hash, extras.

    meta.json is part of a DVC output, so it holds only what identical work reproduces exactly:
    run-time figures (seconds, rates) and the git commit belong in MLflow and the stage's runtime
    file (:func:`write_runtime`); passing one here is a programming error, caught at once.
    """
    meta = {"schema_version": schema_version, "params_hash": params_hash, "counts": counts, **extra}
    bad = _runtime_keys(meta)
    if bad:
        raise ValueError(f"meta.json must not hold run-time figures: {', '.join(bad)}")
    return write_json(Path(out_dir) / META_NAME, meta)


def write_runtime(path: Path | None, figures: dict, project_dir: Path | None = None) -> dict:
    """Write a stage's run-time figures (plus the git commit) to ``path`` (when given); returns them.

    This file is a DVC metrics file that no stage depends on, so its changing numbers never make
    anything stale.
    """
    out = {**figures, "git_commit": git_commit(project_dir)}
    if path is not None:
        write_json(Path(path), out)
    return out


def file_sha256(path: Path) -> str:
    """Hex SHA-256 of a file's bytes (shard checksums in meta.json)."""
    digest = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def read_meta(out_dir: Path) -> dict:
    path = Path(out_dir) / META_NAME
    if not path.is_file():
        raise ArtifactError(f"{path}: missing; the stage that writes {out_dir} did not finish (rerun it)")
    try:
        return json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise ArtifactError(f"{path}: corrupt JSON ({exc.msg}); rerun the stage") from None
