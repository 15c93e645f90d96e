"""Process helpers for the kill/resume tests (Linux /proc): a process's children, and whether a
process still runs. ``tests/`` is on sys.path through ``tests/conftest.py``."""

from __future__ import annotations

from pathlib import Path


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
