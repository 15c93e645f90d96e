"""The table builders: the same Arrow arrays (and Parquet bytes) as ``pa.array``, without pandas."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pyarrow as pa
import pytest

from neuroplan.codec import ACTION_DIM, STATE_DIM
from neuroplan.data import schema
from neuroplan.data.schema import (
    TRAJECTORY_SCHEMA,
    TRANSITION_SCHEMA,
    trajectories_table,
    transitions_table,
    write_part,
)


def _transition_columns(rng: np.random.Generator, n: int) -> dict[str, np.ndarray]:
    return {
        "setup_id": rng.integers(0, 10**9, n),
        "step": rng.integers(0, 50, n),
        "category": rng.integers(0, 3, n),
        "s": rng.normal(size=(n, STATE_DIM)),
        "a": rng.normal(size=(n, ACTION_DIM)),
        "a_real": rng.normal(size=(n, 7)),
        "s_next": rng.normal(size=(n, STATE_DIM)),
        "collided": rng.random(n) < 0.3,
        "table_contact": rng.random(n) < 0.1,
        "self_collision": rng.random(n) < 0.05,
    }


def _reference(columns: dict, schema: pa.Schema) -> pa.Table:
    """The table as ``pa.array`` builds it from Python lists."""
    arrays = [pa.array([np.asarray(v).tolist() for v in columns[f.name]], f.type) for f in schema]
    return pa.Table.from_arrays(arrays, schema=schema)


@pytest.mark.parametrize("n", [0, 1, 13, 64])  # 13: bools that do not fill their last byte
def test_transitions_table_equals_pa_array_and_writes_the_same_bytes(tmp_path, n):
    cols = _transition_columns(np.random.default_rng(n), n)
    table, expected = transitions_table(cols), _reference(cols, TRANSITION_SCHEMA)
    assert table.equals(expected)
    a, b = write_part(tmp_path / "a.parquet", table, {}), write_part(tmp_path / "b.parquet", expected, {})
    assert a.read_bytes() == b.read_bytes()


def test_trajectories_table_equals_pa_array_with_ragged_and_empty_rows():
    rng = np.random.default_rng(3)
    rows = [
        {
            "traj_id": k,
            "has_obstacle": k % 2 == 0,
            "theta_goal": rng.normal(size=7),
            "states": rng.normal(size=(length, STATE_DIM)),
            "actions": np.array(rng.normal(size=(length - 1, ACTION_DIM)) if length > 1 else []),
        }
        for k, length in enumerate([5, 1, 52, 2])
    ]
    table = trajectories_table(rows)
    columns = {f.name: [r.get(f.name) for r in rows] for f in TRAJECTORY_SCHEMA}
    columns["length"] = [len(r["states"]) for r in rows]
    assert table.equals(_reference(columns, TRAJECTORY_SCHEMA))
    assert trajectories_table([]).num_rows == 0


def test_trajectory_vectors_of_the_wrong_width_are_rejected():
    row = {"traj_id": 0, "has_obstacle": True, "theta_goal": np.zeros(7)}
    row |= {"states": np.zeros((8, STATE_DIM)), "actions": np.zeros((8, STATE_DIM))}
    with pytest.raises(ValueError, match=f"vectors of {ACTION_DIM} values"):
        trajectories_table([row])


def test_building_and_writing_a_shard_leaves_pandas_unimported(tmp_path):
    """A fresh shard worker does not pay pandas' import (0.3 s) to write its part."""
    code = (
        "import sys, numpy as np\n"
        "from neuroplan.data.schema import transitions_table, write_part\n"
        "from neuroplan.codec import STATE_DIM, ACTION_DIM\n"
        "n = 4\n"
        "cols = {k: np.zeros(n, int) for k in ('setup_id', 'step', 'category')}\n"
        "cols |= {k: np.zeros(n, bool) for k in ('collided', 'table_contact', 'self_collision')}\n"
        "cols |= {'s': np.zeros((n, STATE_DIM)), 's_next': np.zeros((n, STATE_DIM))}\n"
        "cols |= {'a': np.zeros((n, ACTION_DIM)), 'a_real': np.zeros((n, 7))}\n"
        f"path = __import__('pathlib').Path({str(tmp_path / 'p.parquet')!r})\n"
        "write_part(path, transitions_table(cols), {})\n"
        "print('pandas' in sys.modules)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


def test_shards_are_parsed_from_memory_arrow_owns(tmp_path, monkeypatch):
    """Regression (issue 25): ``neuroplan show --dataset`` now and then aborted at exit with rc 134
    ("terminate called without an active exception") when a table parsed from the Python bytes of a
    shard outlived them into interpreter teardown. The abort is intermittent, so this holds the
    mechanism: every shard reaches Parquet as a buffer Arrow allocated, never as (a view of) bytes."""
    table = transitions_table(_transition_columns(np.random.default_rng(0), 16))
    path = write_part(tmp_path / "part-00000.parquet", table, {})
    sources, real = [], schema.pa.BufferReader
    monkeypatch.setattr(schema.pa, "BufferReader", lambda src: sources.append(src) or real(src))
    read, _ = schema._read(path, TRANSITION_SCHEMA)
    assert read.equals(table)
    assert sources and all(isinstance(s, pa.Buffer) and s.is_mutable for s in sources)
