"""Corrupt, truncated, mis-typed or unfinished datasets give a one-line ArtifactError naming the
file (SPEC §9); ``summarise`` reports transitions and trajectories datasets."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from neuroplan.data.schema import (
    read_theta_goal,
    read_trajectories,
    read_transitions,
    transitions_table,
    write_part,
)
from neuroplan.data.summary import summarise
from neuroplan.errors import ArtifactError, NeuroplanError


@pytest.fixture
def d2_copy(tiny_data, tmp_path) -> Path:
    return Path(shutil.copytree(tiny_data.root / "d2", tmp_path / "d2"))


@pytest.fixture
def d3_copy(tiny_data, tmp_path) -> Path:
    return Path(shutil.copytree(tiny_data.root / "d3", tmp_path / "d3"))


def _error(reader, path: Path) -> str:
    with pytest.raises(ArtifactError) as info:
        reader(path)
    msg = str(info.value)
    assert isinstance(info.value, NeuroplanError)
    assert "\n" not in msg and msg, f"not a one-line message: {msg!r}"
    assert "Traceback" not in msg
    return msg


def test_truncated_part_is_rejected_naming_the_file(d2_copy):
    part = d2_copy / "part-00001.parquet"
    part.write_bytes(part.read_bytes()[:1000])
    msg = _error(read_transitions, d2_copy)
    assert str(part) in msg and "Parquet" in msg


def test_garbage_part_is_rejected_naming_the_file(d3_copy):
    part = d3_copy / "part-00000.parquet"
    part.write_bytes(b"this is not parquet at all" * 10)
    assert str(part) in _error(read_trajectories, d3_copy)
    assert str(part) in _error(read_theta_goal, d3_copy)


def test_empty_part_is_rejected(d2_copy):
    part = d2_copy / "part-00000.parquet"
    part.write_bytes(b"")
    assert str(part) in _error(read_transitions, d2_copy)


def test_missing_column_is_a_schema_error_naming_file_and_column(d2_copy):
    part = d2_copy / "part-00000.parquet"
    pq.write_table(pq.read_table(part).drop(["collided"]), part)
    msg = _error(read_transitions, d2_copy)
    assert str(part) in msg and "collided" in msg and "schema" in msg


def test_wrong_column_type_is_a_schema_error(d2_copy):
    part = d2_copy / "part-00001.parquet"
    t = pq.read_table(part)
    t = t.set_column(t.schema.get_field_index("step"), "step", t["step"].cast(pa.int64()))
    pq.write_table(t, part)
    msg = _error(read_transitions, d2_copy)
    assert str(part) in msg and "schema" in msg


def test_trajectories_read_as_transitions_is_rejected(tiny_data):
    msg = _error(read_transitions, tiny_data.root / "d3")
    assert "part-00000.parquet" in msg and "schema" in msg
    assert "schema" in _error(read_trajectories, tiny_data.root / "d1")


def test_missing_meta_means_unfinished(d2_copy):
    (d2_copy / "meta.json").unlink()
    msg = _error(read_transitions, d2_copy)
    assert "meta.json" in msg and str(d2_copy) in msg


def test_missing_dataset_and_empty_folder(tmp_path):
    assert "not found" in _error(read_transitions, tmp_path / "nope")
    (tmp_path / "empty").mkdir()
    assert "no part-" in _error(read_trajectories, tmp_path / "empty")


@pytest.mark.usefixtures("raw_tables")
def test_nan_values_are_rejected(d2_copy):
    part = d2_copy / "part-00000.parquet"
    t = pq.read_table(part)
    cols = {}
    for name in t.column_names:
        col = t[name].combine_chunks()
        cols[name] = (
            np.asarray(col.flatten()).reshape(len(col), -1)
            if name in ("s", "a", "a_real", "s_next")
            else col.to_numpy(zero_copy_only=False)
        )
    cols["s_next"] = cols["s_next"].copy()
    cols["s_next"][3, 0] = np.nan
    write_part(part, transitions_table(cols), {"job_hash": "x", "index": 0, "stats": {}})
    msg = _error(read_transitions, d2_copy)
    assert "NaN" in msg and "s_next" in msg


def test_valid_single_file_reads(tiny_data):
    t = read_transitions(tiny_data.root / "test" / "part-00000.parquet")
    assert len(t) == tiny_data.data.test_transitions


def test_summarise_transitions_and_trajectories(tiny_data):
    text = summarise(tiny_data.root / "d1")
    assert f"transitions      {tiny_data.data.d1_transitions}" in text
    assert "obstacle : free            9.00 : 1" in text
    assert "colliding : non-colliding  4.00 : 1" in text
    assert "meta: schema v1" in text
    text = summarise(tiny_data.root / "d3")
    assert f"trajectories     {tiny_data.data.d3_trajectories}" in text
    assert "length histogram" in text and "meta: schema v1" in text
    with pytest.raises(ArtifactError):
        summarise(tiny_data.root / "missing")


def test_summarise_reports_a_missing_meta(d2_copy):
    (d2_copy / "meta.json").unlink()
    with pytest.raises(ArtifactError, match=r"meta\.json"):
        summarise(d2_copy)
