"""Shard checksums and counts in meta.json (issue 14 items 1-3): identical work writes identical
meta.json; a shard damaged inside (footer intact) is regenerated on resume and refused on read; a
missing shard is caught by the readers and by ``neuroplan inspect``."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pyarrow.parquet as pq
import pytest
from typer.testing import CliRunner

from neuroplan.artifacts import file_sha256, is_runtime_key
from neuroplan.cli import app
from neuroplan.data.schema import part_metadata, read_trajectories, read_transitions
from neuroplan.data.summary import summarise
from neuroplan.errors import ArtifactError


def flip_inside(path: Path) -> None:
    """Flip bytes in the middle of a shard: the footer (and so its metadata) still reads fine."""
    data = bytearray(path.read_bytes())
    mid = len(data) // 2
    for i in range(mid, mid + 8):
        data[i] ^= 0xFF
    path.write_bytes(bytes(data))
    assert part_metadata(path) is not None  # the old resume check would take this shard as finished


def _copy(tiny_data, tmp_path: Path, names) -> Path:
    for n in names:
        shutil.copytree(tiny_data.root / n, tmp_path / n)
    return tmp_path


def _runtime_keys(obj, prefix: str = "") -> list[str]:
    if not isinstance(obj, dict):
        return []
    out = []
    for k, v in obj.items():
        out += [f"{prefix}{k}"] if is_runtime_key(k) else _runtime_keys(v, f"{prefix}{k}.")
    return out


def test_meta_records_every_shard_and_no_run_time_figures(tiny_data, gen) -> None:
    for name in (*gen.transition_sets, *gen.trajectory_sets):
        folder = tiny_data.root / name
        meta = json.loads((folder / "meta.json").read_text())
        files = sorted(p.name for p in folder.glob("part-*.parquet"))
        assert sorted(meta["checksums"]) == files, name
        for f in files:
            rec = meta["checksums"][f]
            assert rec["sha256"] == file_sha256(folder / f)
            assert rec["rows"] == pq.read_metadata(folder / f).num_rows
        assert _runtime_keys(meta) == [], name
    for m in (tiny_data.transition_metrics, tiny_data.trajectory_metrics):
        assert _runtime_keys(m) == []  # the DVC metrics files: no seconds, rates or commit either


def test_identical_work_writes_identical_meta_and_metrics(tiny_data, tiny, gen, tmp_path) -> None:
    """A second generation (all shards reused) leaves every meta.json and the metrics file
    byte-identical, so DVC sees the same output hash and nothing downstream goes stale."""
    root = _copy(tiny_data, tmp_path, gen.transition_sets)
    before = {n: (root / n / "meta.json").read_bytes() for n in gen.transition_sets}
    (root / "metrics").mkdir()
    gen.transitions(tiny, root)
    after = {n: (root / n / "meta.json").read_bytes() for n in gen.transition_sets}
    assert after == before
    # A from-scratch run into another folder gives the same metrics file bytes too.
    fresh = tmp_path / "fresh"
    m1 = gen.transitions(tiny, fresh)
    assert m1 == tiny_data.transition_metrics
    for n in gen.transition_sets:
        assert (fresh / n / "meta.json").read_bytes() == before[n]


def test_damaged_shard_is_regenerated_on_resume(tiny_data, tiny, gen, tmp_path) -> None:
    root = _copy(tiny_data, tmp_path, gen.transition_sets)
    part = root / "d1" / "part-00001.parquet"
    good = part.read_bytes()
    untouched = (root / "d1" / "part-00000.parquet").stat().st_mtime_ns
    flip_inside(part)
    gen.transitions(tiny, root)
    assert part.read_bytes() == good
    assert (root / "d1" / "part-00000.parquet").stat().st_mtime_ns == untouched  # only the bad one redone


@pytest.mark.usefixtures("gen")
def test_damaged_shard_is_refused_on_read(tiny_data, tmp_path) -> None:
    root = _copy(tiny_data, tmp_path, ("d2", "d3"))
    for name, reader in (("d2", read_transitions), ("d3", read_trajectories)):
        part = root / name / "part-00000.parquet"
        flip_inside(part)
        with pytest.raises(ArtifactError) as info:
            reader(root / name)
        msg = str(info.value)
        assert str(root / name) in msg and "\n" not in msg
        # A content check (unreadable page, NaN, bad quaternion) may name the problem first; the
        # checksum catches whatever decodes cleanly.
        assert any(w in msg for w in ("checksum", "Parquet", "NaN", "quaternion")), msg


@pytest.mark.parametrize(("name", "reader"), [("d2", read_transitions), ("tm_test", read_trajectories)])
def test_missing_shard_is_caught_by_readers_and_inspect(tiny_data, tmp_path, name, reader) -> None:
    folder = Path(shutil.copytree(tiny_data.root / name, tmp_path / name))
    (folder / "part-00001.parquet").unlink()
    with pytest.raises(ArtifactError, match=r"shard part-00001\.parquet missing"):
        reader(folder)
    with pytest.raises(ArtifactError, match="missing"):
        summarise(folder)
    result = CliRunner().invoke(app, ["inspect", str(folder)])
    assert result.exit_code == 1
    assert result.stderr.startswith("error:") and "part-00001.parquet missing" in result.stderr
    assert result.stderr.strip().count("\n") == 0


def test_extra_or_short_shard_is_caught(tiny_data, tmp_path) -> None:
    folder = Path(shutil.copytree(tiny_data.root / "d2", tmp_path / "d2"))
    shutil.copy(folder / "part-00000.parquet", folder / "part-00007.parquet")
    with pytest.raises(ArtifactError, match=r"part-00007\.parquet is not listed"):
        read_transitions(folder)


def test_dataset_without_checksums_still_checks_counts(tiny_data, tmp_path) -> None:
    """Datasets written before checksums existed: the shard count and total in meta.json are used."""
    folder = Path(shutil.copytree(tiny_data.root / "d2", tmp_path / "d2"))
    meta = json.loads((folder / "meta.json").read_text())
    del meta["checksums"]
    (folder / "meta.json").write_text(json.dumps(meta))
    assert len(read_transitions(folder)) == meta["counts"]["transitions"]
    (folder / "part-00000.parquet").unlink()
    with pytest.raises(ArtifactError, match=r"part-00000\.parquet missing"):
        read_transitions(folder)


def test_valid_looking_modified_shard_is_caught_by_checksum(tiny_data, tmp_path) -> None:
    """Rows swapped, every value still valid: only the checksum can tell, and it does."""
    import pyarrow as pa

    folder = Path(shutil.copytree(tiny_data.root / "d2", tmp_path / "d2"))
    part = folder / "part-00000.parquet"
    table = pq.read_table(part)
    swapped = table.take(pa.array(list(range(table.num_rows))[::-1]))
    pq.write_table(swapped, part, compression="zstd", use_dictionary=False, write_statistics=False)
    with pytest.raises(ArtifactError, match=r"part-00000\.parquet: checksum differs from meta\.json"):
        read_transitions(folder)


def test_resume_rate_counts_only_generated_rows(tiny_data, tiny, gen, tmp_path) -> None:
    """After a resume that reused every shard, the rate is 0/s, not transitions/elapsed (23,579/s)."""
    from dataclasses import replace

    from neuroplan.pipeline.data_stages import generate_transitions

    root = _copy(tiny_data, tmp_path, gen.transition_sets)
    (root / "d2" / "part-00000.parquet").unlink()
    runtime = root / "runtime.json"
    data = replace(tiny.data, workers=1)
    outs = {n: root / n for n in gen.transition_sets}
    generate_transitions(tiny.scene, data, outs, root / "m.json", gen.ctx(root), runtime)
    figures = json.loads(runtime.read_text())
    assert figures["d1"]["generated_shards"] == 0 and figures["d1"]["transitions_per_s"] == 0.0
    assert figures["d2"]["generated_shards"] == 1 and figures["d2"]["reused_shards"] == 1
    rows = pq.read_metadata(root / "d2" / "part-00000.parquet").num_rows
    assert figures["d2"]["transitions_per_s"] == pytest.approx(rows / figures["d2"]["seconds"])
    assert "git_commit" in figures and all("seconds" in figures[n] for n in gen.transition_sets)
