"""Explicit pyarrow schemas of the dataset tables, their writers and validating readers.

Vectors are stored as ``fixed_size_list<float64>[n]`` columns (one column per codec vector), which
keeps the 29-state readable as one value per row and lets the reader check dimensions cheaply.
A dataset is a folder of ``part-NNNNN.parquet`` shards plus ``meta.json`` (written last).
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from neuroplan.artifacts import atomic_write, read_meta
from neuroplan.codec import ACTION_DIM, QUAT_HEADS, STATE_DIM
from neuroplan.data.tables import Trajectories, Transitions
from neuroplan.errors import ArtifactError

SCHEMA_VERSION = 1


def _vec(n: int) -> pa.DataType:
    return pa.list_(pa.float64(), n)


TRANSITION_SCHEMA = pa.schema(
    [
        ("setup_id", pa.int64()),
        ("step", pa.int32()),
        ("category", pa.int8()),
        ("s", _vec(STATE_DIM)),
        ("a", _vec(ACTION_DIM)),
        ("a_real", _vec(7)),
        ("s_next", _vec(STATE_DIM)),
        ("collided", pa.bool_()),
        ("table_contact", pa.bool_()),
        ("self_collision", pa.bool_()),
    ]
)
TRAJECTORY_SCHEMA = pa.schema(
    [
        ("traj_id", pa.int64()),
        ("has_obstacle", pa.bool_()),
        ("length", pa.int32()),
        ("theta_goal", _vec(7)),
        ("states", pa.list_(_vec(STATE_DIM))),
        ("actions", pa.list_(_vec(ACTION_DIM))),
    ]
)


def _column(values: np.ndarray | list, dtype: type) -> pa.Array:
    """(N,) Arrow array of ``values`` as numpy ``dtype``, built on the numpy buffer (bools as bits).

    ``pa.array`` gives the same array but first imports pandas, to ask whether the input is a
    pandas object: 0.3 s in every freshly spawned shard worker.
    """
    arr = np.ascontiguousarray(values, dtype=dtype).reshape(-1)
    data = np.packbits(arr, bitorder="little") if arr.dtype == np.bool_ else arr
    return pa.Array.from_buffers(pa.from_numpy_dtype(arr.dtype), len(arr), [None, pa.py_buffer(data)])


def _fixed(arr: np.ndarray, n: int) -> pa.FixedSizeListArray:
    """(N,) ``fixed_size_list<float64>[n]`` array of the rows of ``arr`` (N, n)."""
    return pa.FixedSizeListArray.from_arrays(_column(arr, np.float64), n)


def _ragged(rows: list[np.ndarray], n: int) -> pa.ListArray:
    """(N,) ``list<fixed_size_list<float64>[n]>`` array; row ``i`` holds ``rows[i]`` (L_i, n)."""
    mats = [np.asarray(r, dtype=np.float64) for r in rows]
    mats = [m.reshape(0, n) if m.size == 0 else m for m in mats]  # an empty row may come as (0,)
    wrong = [m.shape for m in mats if m.shape[1:] != (n,)]
    if wrong:
        raise ValueError(f"each row must hold vectors of {n} values; got an array of shape {wrong[0]}")
    offsets = np.cumsum([0, *(len(m) for m in mats)], dtype=np.int32)
    values = np.concatenate(mats) if mats else np.empty((0, n))
    return pa.ListArray.from_arrays(_column(offsets, np.int32), _fixed(values, n))


def _write_table(path: Path, table: pa.Table, metadata: dict) -> Path:
    meta = {b"neuroplan": json.dumps({"schema_version": SCHEMA_VERSION, **metadata}, sort_keys=True).encode()}
    table = table.replace_schema_metadata(meta)
    # Fixed writer options so that identical data gives identical bytes.
    return atomic_write(
        path,
        lambda tmp: pq.write_table(
            table, tmp, compression="zstd", use_dictionary=False, write_statistics=False
        ),
    )


def transitions_table(t: dict[str, np.ndarray]) -> pa.Table:
    """Arrow table from column arrays (keys as in TRANSITION_SCHEMA)."""
    cols = [
        _column(t["setup_id"], np.int64),
        _column(t["step"], np.int32),
        _column(t["category"], np.int8),
        _fixed(t["s"], STATE_DIM),
        _fixed(t["a"], ACTION_DIM),
        _fixed(t["a_real"], 7),
        _fixed(t["s_next"], STATE_DIM),
        _column(t["collided"], np.bool_),
        _column(t["table_contact"], np.bool_),
        _column(t["self_collision"], np.bool_),
    ]
    return pa.Table.from_arrays(cols, schema=TRANSITION_SCHEMA)


def trajectories_table(rows: list[dict]) -> pa.Table:
    """Arrow table from trajectory dicts (traj_id, has_obstacle, theta_goal, states (L,29),
    actions (L-1,8))."""
    cols = [
        _column([r["traj_id"] for r in rows], np.int64),
        _column([bool(r["has_obstacle"]) for r in rows], np.bool_),
        _column([len(r["states"]) for r in rows], np.int32),
        _fixed(np.array([r["theta_goal"] for r in rows]).reshape(-1, 7), 7),
        _ragged([r["states"] for r in rows], STATE_DIM),
        _ragged([r["actions"] for r in rows], ACTION_DIM),
    ]
    return pa.Table.from_arrays(cols, schema=TRAJECTORY_SCHEMA)


def write_part(path: Path, table: pa.Table, metadata: dict) -> Path:
    return _write_table(path, table, metadata)


def part_metadata(path: Path) -> dict | None:
    """The neuroplan metadata of a shard file, or None when the file is unreadable/partial."""
    try:
        raw = pq.read_schema(path).metadata or {}
        return json.loads(raw[b"neuroplan"])
    except Exception:
        return None


def _arrow_owned(data: bytes) -> pa.Buffer:
    """A copy of ``data`` in memory Arrow allocated.

    A table parsed from the Python bytes themselves points into them; one still alive at
    interpreter exit (e.g. held by an error's traceback) is freed during teardown, which aborted
    the process now and then (rc 134, "terminate called without an active exception"), at least
    with torch loaded.
    """
    buf = pa.allocate_buffer(len(data))
    pa.FixedSizeBufferWriter(buf).write(data)
    return buf


def _read(path: Path, schema: pa.Schema) -> tuple[pa.Table, list[Path]]:
    """The dataset as one table, and the shards whose bytes differ from meta.json's checksums.

    The caller raises for those only after its content checks, so that a specific problem (NaN,
    a bad quaternion) is named before the generic "checksum differs".
    """
    path = Path(path)
    if not path.exists():
        raise ArtifactError(f"{path}: not found; run the stage that generates it (dvc repro)")
    files = sorted(path.glob("part-*.parquet")) if path.is_dir() else [path]
    if not files:
        raise ArtifactError(f"{path}: no part-*.parquet files; the dataset is empty or unfinished")
    if path.is_dir() and not (path / "meta.json").is_file():
        raise ArtifactError(f"{path}: meta.json missing, generation did not finish; rerun the stage")
    records = _check_files(path, files) if path.is_dir() else {}
    tables, damaged = [], []
    for f in files:
        data = f.read_bytes()  # read once: parsed from memory, then hashed for the check
        try:
            t = pq.read_table(pa.BufferReader(_arrow_owned(data)))
        except Exception as exc:
            first = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
            raise ArtifactError(f"{f}: not a readable Parquet file ({first})") from None
        if t.schema.remove_metadata() != schema:
            names = set(t.schema.names) ^ set(schema.names)
            what = f"columns differ: {sorted(names)}" if names else "column types differ"
            raise ArtifactError(f"{f}: wrong schema ({what}); expected neuroplan schema v{SCHEMA_VERSION}")
        want = records.get(f.name)
        if want is not None and "sha256" in want and hashlib.sha256(data).hexdigest() != want["sha256"]:
            damaged.append(f)
        if want is not None and "rows" in want and t.num_rows != want["rows"]:
            raise ArtifactError(f"{f}: {t.num_rows} rows, meta.json records {want['rows']}; rerun the stage")
        tables.append(t.replace_schema_metadata(None))
    table = pa.concat_tables(tables)
    _check_total(path, table.num_rows)
    return table, damaged


def _raise_damaged(damaged: list[Path]) -> None:
    if damaged:
        raise ArtifactError(
            f"{damaged[0]}: checksum differs from meta.json (damaged or modified); rerun the stage "
            "that generates it (it regenerates this shard)"
        )


def _check_files(path: Path, files: list[Path]) -> dict[str, dict]:
    """Compare the shard files with meta.json; returns its per-file records ({} for old datasets).

    Without this a missing shard would go unnoticed: the remaining ones read fine, and training
    would proceed on part of the data.
    """
    meta = read_meta(path)
    records = meta.get("checksums")
    present = {f.name for f in files}
    if isinstance(records, dict):
        expected = set(records)
    elif isinstance(meta.get("shards"), int):  # datasets written before checksums were recorded
        expected = {f"part-{i:05d}.parquet" for i in range(meta["shards"])}
        records = {}
    else:
        return {}
    missing, extra = sorted(expected - present), sorted(present - expected)
    if missing:
        raise ArtifactError(
            f"{path}: shard {missing[0]} missing ({len(missing)} of {len(expected)} listed in meta.json); "
            "rerun the stage that generates it"
        )
    if extra:
        raise ArtifactError(f"{path}: {extra[0]} is not listed in meta.json; remove it or rerun the stage")
    return records


def _check_total(path: Path, rows: int) -> None:
    """The rows read must equal the count meta.json records for the dataset."""
    if not path.is_dir():
        return
    counts = read_meta(path).get("counts")
    counts = counts if isinstance(counts, dict) else {}
    for key in ("transitions", "trajectories"):
        if isinstance(counts.get(key), int) and counts[key] != rows:
            raise ArtifactError(
                f"{path}: read {rows} {key}, meta.json records {counts[key]}; rerun the stage"
            )


def _matrix(col: pa.ChunkedArray | pa.Array, n: int) -> np.ndarray:
    if isinstance(col, pa.ChunkedArray):
        col = col.combine_chunks()
    flat = col.flatten().to_numpy(zero_copy_only=False)
    return np.array(flat, dtype=np.float64).reshape(-1, n)  # a writable copy (torch needs one)


def _check_states(name: str, s: np.ndarray, where: Path) -> None:
    if not np.all(np.isfinite(s)):
        raise ArtifactError(f"{where}: column {name} holds NaN/inf values; regenerate the dataset")
    for h in QUAT_HEADS:
        q = s[:, h.slice]
        with np.errstate(over="ignore", invalid="ignore"):  # damaged bytes can hold huge values
            norm = np.linalg.norm(q, axis=1)
        sentinel = np.all(q == -2.0, axis=1)
        if not np.all(sentinel | (np.abs(norm - 1) < 1e-6)):
            raise ArtifactError(f"{where}: column {name}.{h.name} has non-unit quaternions; regenerate")


def read_transitions(path: Path) -> Transitions:
    """Read and validate a transitions dataset (folder or single file)."""
    t, damaged = _read(path, TRANSITION_SCHEMA)
    s, s_next = _matrix(t["s"], STATE_DIM), _matrix(t["s_next"], STATE_DIM)
    a, a_real = _matrix(t["a"], ACTION_DIM), _matrix(t["a_real"], 7)
    _check_states("s", s, path)
    _check_states("s_next", s_next, path)
    if not (np.all(np.isfinite(a)) and np.all(np.isfinite(a_real))):
        raise ArtifactError(f"{path}: action columns hold NaN/inf values; regenerate the dataset")
    category = t["category"].to_numpy()
    if not np.isin(category, (0, 1, 2)).all():
        raise ArtifactError(f"{path}: column category has values outside 0/1/2")
    _raise_damaged(damaged)
    return Transitions(np.array(t["setup_id"].to_numpy()), np.array(category), s, a, a_real, s_next)


def read_trajectories(path: Path) -> Trajectories:
    """Read and validate a trajectories dataset (folder or single file)."""
    t, damaged = _read(path, TRAJECTORY_SCHEMA)
    lengths = t["length"].to_numpy()
    flat_s = _matrix(t["states"].combine_chunks().flatten(), STATE_DIM)
    flat_a = _matrix(t["actions"].combine_chunks().flatten(), ACTION_DIM)
    if len(flat_s) != lengths.sum() or len(flat_a) != (lengths - 1).sum():
        raise ArtifactError(f"{path}: trajectory lengths do not match the stored states/actions")
    _check_states("states", flat_s, path)
    _raise_damaged(damaged)
    s_split = np.split(flat_s, np.cumsum(lengths)[:-1])
    a_split = np.split(flat_a, np.cumsum(lengths - 1)[:-1])
    return Trajectories(
        np.array(t["traj_id"].to_numpy()),
        np.array(t["has_obstacle"].to_numpy(zero_copy_only=False)),
        s_split,
        a_split,
    )


def read_theta_goal(path: Path) -> np.ndarray:
    """(N, 7) goal configurations of a trajectories dataset."""
    t, damaged = _read(path, TRAJECTORY_SCHEMA)
    _raise_damaged(damaged)
    return _matrix(t["theta_goal"], 7)
