"""Atomic writes and ``meta.json`` (SPEC §9: nothing already written is lost)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from neuroplan.artifacts import (
    META_NAME,
    atomic_write,
    read_meta,
    source_hash,
    write_json,
    write_meta,
    write_runtime,
    write_text,
)
from neuroplan.errors import ArtifactError


class BoomError(RuntimeError):
    pass


def test_atomic_write_keeps_original_when_writer_raises(tmp_path: Path) -> None:
    target = tmp_path / "out.txt"
    target.write_text("original")

    def half_write(tmp: Path) -> None:
        tmp.write_text("partial")
        raise BoomError

    with pytest.raises(BoomError):
        atomic_write(target, half_write)
    assert target.read_text() == "original"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.txt"]  # no temp file left behind


def test_atomic_write_new_file_absent_after_failure(tmp_path: Path) -> None:
    target = tmp_path / "sub" / "new.bin"
    with pytest.raises(KeyboardInterrupt):
        atomic_write(target, lambda tmp: (tmp.write_bytes(b"x"), (_ for _ in ()).throw(KeyboardInterrupt)))
    assert not target.exists()
    assert list(target.parent.iterdir()) == []


def test_atomic_write_replaces_and_creates_parents(tmp_path: Path) -> None:
    target = tmp_path / "a" / "b" / "c.txt"
    assert atomic_write(target, lambda tmp: tmp.write_text("one")) == target
    write_text(target, "two")
    assert target.read_text() == "two"
    assert sorted(p.name for p in target.parent.iterdir()) == ["c.txt"]


def test_write_json_numpy_values(tmp_path: Path) -> None:
    np = pytest.importorskip("numpy")
    path = write_json(tmp_path / "m.json", {"a": np.float32(0.5), "b": np.arange(3), "c": 1})
    assert json.loads(path.read_text()) == {"a": 0.5, "b": [0, 1, 2], "c": 1}


def test_write_and_read_meta(tmp_path: Path) -> None:
    out = tmp_path / "d1"
    path = write_meta(out, 3, "abc123", {"transitions": 10}, seed=5, shards=2)
    assert path == out / META_NAME
    meta = read_meta(out)
    assert meta["schema_version"] == 3
    assert meta["params_hash"] == "abc123"
    assert meta["counts"] == {"transitions": 10}
    assert meta["seed"] == 5 and meta["shards"] == 2
    # meta.json is a DVC output: nothing that changes between identical runs (issue 14 item 1)
    assert "git_commit" not in meta


def test_write_meta_is_identical_for_identical_work(tmp_path: Path) -> None:
    a = write_meta(tmp_path / "a", 1, "h", {"transitions": 10}, seed=5).read_bytes()
    b = write_meta(tmp_path / "b", 1, "h", {"transitions": 10}, seed=5).read_bytes()
    assert a == b


@pytest.mark.parametrize(
    "counts", [{"seconds": 1.0}, {"transitions_per_s": 3.0}, {"x": {"train_seconds": 2.0}}, {"epoch_s": 1}]
)
def test_write_meta_rejects_run_time_figures(tmp_path: Path, counts: dict) -> None:
    with pytest.raises(ValueError, match="run-time figures"):
        write_meta(tmp_path / "d", 1, "h", counts)
    assert not (tmp_path / "d" / META_NAME).exists()


def test_write_runtime_carries_the_commit(tmp_path: Path) -> None:
    out = write_runtime(tmp_path / "rt.json", {"seconds": 1.5}, tmp_path)
    assert json.loads((tmp_path / "rt.json").read_text()) == out
    assert out["seconds"] == 1.5 and "git_commit" in out
    assert write_runtime(None, {"seconds": 2.0})["seconds"] == 2.0  # no path: figures only


def test_read_meta_missing_is_one_line(tmp_path: Path) -> None:
    with pytest.raises(ArtifactError, match=r"meta\.json: missing") as info:
        read_meta(tmp_path / "nothing")
    assert "\n" not in str(info.value)


def test_read_meta_corrupt_is_one_line(tmp_path: Path) -> None:
    (tmp_path / META_NAME).write_text('{"schema_version": 1, "counts": {')
    with pytest.raises(ArtifactError, match="corrupt JSON") as info:
        read_meta(tmp_path)
    assert "\n" not in str(info.value)


def test_atomic_write_gives_normal_file_mode(tmp_path: Path) -> None:
    """Not mkstemp's 0600: a written params.yaml or report must be readable like any other file."""
    import os

    mask = os.umask(0o022)
    try:
        new = write_text(tmp_path / "new.txt", "x")
        assert new.stat().st_mode & 0o777 == 0o644
        kept = tmp_path / "kept.txt"
        kept.write_text("old")
        kept.chmod(0o640)
        write_text(kept, "new")
        assert kept.stat().st_mode & 0o777 == 0o640
    finally:
        os.umask(mask)


def test_source_hash_follows_code_not_location(tmp_path: Path) -> None:
    a, b = tmp_path / "a" / "pkg", tmp_path / "b" / "pkg"
    for root in (a, b):
        (root / "sub").mkdir(parents=True)
        (root / "mod.py").write_text("x = 1\n")
        (root / "sub" / "deep.py").write_text("y = 2\n")
        (root / "notes.txt").write_text("ignored")
    assert source_hash([a]) == source_hash([b])  # same code elsewhere: same hash
    (b / "notes.txt").write_text("changed, but not code")
    assert source_hash([a]) == source_hash([b])
    (b / "sub" / "deep.py").write_text("y = 3\n")
    assert source_hash([a]) != source_hash([b])


def test_a_full_disk_is_one_line_and_leaves_nothing(tmp_path: Path) -> None:
    """A real ENOSPC (the kernel's /dev/full) mid-write: one-line ArtifactError, no file, no temp."""
    target = tmp_path / "out.bin"

    def write(tmp: Path) -> None:
        tmp.write_bytes(b"partial")
        with open("/dev/full", "wb") as full:
            full.write(b"x" * 65536)
            full.flush()

    with pytest.raises(ArtifactError) as exc:
        atomic_write(target, write)
    assert "No space left on device" in str(exc.value) and str(target) in str(exc.value)
    assert "\n" not in str(exc.value)
    assert list(tmp_path.iterdir()) == []
