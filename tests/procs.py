"""Process helpers for the kill/resume tests (Linux /proc): a process's children, and whether a
process still runs; a command run on a full disk. ``tests/`` is on sys.path through ``tests/conftest.py``."""

from __future__ import annotations

import shutil
import subprocess
import time
from pathlib import Path

import pytest


def children(pid: int) -> list[int]:
    """PIDs whose parent is ``pid``."""
    out = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid:
            out.append(int(stat.parent.name))
    return out


def alive(pid: int) -> bool:
    """Running (not gone, not a zombie waiting to be reaped)."""
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


HANG_GUARD_S = 120.0  # a hang guard, not a speed bound: a loaded machine is slow, never stuck


def wait_gone(pids: list[int], what: str) -> None:
    """Wait until none of ``pids`` runs; fail only if they are still there after the hang guard."""
    deadline = time.monotonic() + HANG_GUARD_S
    while running := [p for p in pids if alive(p)]:
        assert time.monotonic() < deadline, f"{what} {running} still running after {HANG_GUARD_S:g} s"
        time.sleep(0.05)


def ray_session_processes(driver_pid: int) -> list[int]:
    """Running processes of the local Ray instance that driver ``driver_pid`` started (Ray names
    the session ``session_<date>_<time>_<us>_<driver pid>`` and passes it to every process)."""
    tag = f"_{driver_pid}".encode()
    out = []
    for cmdline in Path("/proc").glob("[0-9]*/cmdline"):
        try:
            args = cmdline.read_bytes().split(b"\0")
        except OSError:
            continue
        if any(b"session_" in a and (a.endswith(tag) or tag + b"/" in a) for a in args):
            pid = int(cmdline.parent.name)
            if alive(pid):
                out.append(pid)
    return out


# Mounts a tiny tmpfs with options $1 on $2 in a private mount namespace, fills it when $3 is
# "fill", runs the rest of the arguments there, lists the files left on it after "--- left:" and
# exits with the command's status.
_ON_TMPFS = """mount -t tmpfs -o "$1" tmpfs "$2" || exit 97
[ "$3" = fill ] && dd if=/dev/zero of="$2/.fill" bs=4k 2>/dev/null
dir=$2; shift 3
"$@"; rc=$?
echo "--- left:"; cd "$dir" && find . -mindepth 1 -type f ! -name .fill
exit $rc"""


def on_tmpfs(
    mount: Path, cmd: list[str], options: str, fill: bool, **kwargs
) -> tuple[subprocess.CompletedProcess, list[str]]:
    """Run ``cmd`` with a private tmpfs (mount ``options``, filled when ``fill``) on ``mount``.

    Returns the process and the files left on the tmpfs (paths below ``mount``, not the filler).
    Skips the test where no mount namespace can be made (``unshare -rm``: needs user namespaces
    or root).
    """
    if shutil.which("unshare") is None:
        pytest.skip("no unshare(1) here for a private tmpfs")
    mount.mkdir(parents=True, exist_ok=True)
    script = ["sh", "-c", _ON_TMPFS, "sh", options, str(mount), "fill" if fill else "-", *cmd]
    out = subprocess.run(["unshare", "-rm", *script], capture_output=True, text=True, **kwargs)
    if out.returncode == 97 or "unshare:" in out.stderr:
        pytest.skip(f"no private tmpfs here: {out.stderr.strip()[:200]}")
    stdout, _, left = out.stdout.rpartition("--- left:")
    out.stdout = stdout
    return out, [name.removeprefix("./") for name in left.split()]


def on_full_disk(mount: Path, cmd: list[str], **kwargs) -> tuple[subprocess.CompletedProcess, list[str]]:
    """Run ``cmd`` with ``mount`` (an empty folder) a full file system: a real ENOSPC on write."""
    return on_tmpfs(mount, cmd, "size=64k", True, **kwargs)


def on_read_only_disk(mount: Path, cmd: list[str], **kwargs) -> tuple[subprocess.CompletedProcess, list[str]]:
    """Run ``cmd`` with ``mount`` a read-only file system (EROFS on write, even for root)."""
    return on_tmpfs(mount, cmd, "size=64k,ro", False, **kwargs)
