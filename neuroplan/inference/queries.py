"""Planning queries on disk (SPEC §8): the query Parquet schema, its validating reader and writers.

A query is one reach: start configuration, goal cube pose, obstacle pose or none, and optionally the
goal configuration. The file format is documented in ``docs/PLANNING.md``; :data:`QUERY_SCHEMA` is
the canonical schema. The reader also accepts what pandas writes (``list<double>`` instead of
``fixed_size_list``, an all-null column typed ``null``) and checks every row's size instead.

No pybullet here: checks that need the robot (joint limits) take the limits as arrays; IK and FK
happen in :mod:`neuroplan.inference.batch` through :class:`neuroplan.sim.Scene`.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from neuroplan.artifacts import atomic_write
from neuroplan.codec import STATE, has_obstacle
from neuroplan.errors import ArtifactError

MAX_COORD_M = 5.0  # |x|, |y|, |z| of a goal or obstacle centre; the arm reaches ~1.3 m
QUAT_TOL = 1e-3  # | |q| - 1 | accepted for goal_quat / obstacle_quat
# Vector columns: name -> (size, nullable). theta_goal is also optional (may be absent).
VECTOR_COLUMNS: dict[str, tuple[int, bool]] = {
    "theta_start": (7, False),
    "goal_xyz": (3, False),
    "goal_quat": (4, False),
    "obstacle_xyz": (3, True),
    "obstacle_quat": (4, True),
    "theta_goal": (7, True),
}
OPTIONAL_COLUMNS = ("theta_goal",)
QUAT_COLUMNS = ("goal_quat", "obstacle_quat")
_PANDAS_INDEX = re.compile(r"^__index_level_\d+__$")


def _vec(n: int) -> pa.DataType:
    return pa.list_(pa.float64(), n)


QUERY_SCHEMA = pa.schema(
    [pa.field("query_id", pa.int64(), nullable=False)]
    + [pa.field(name, _vec(n), nullable=nullable) for name, (n, nullable) in VECTOR_COLUMNS.items()]
)


@dataclass(frozen=True)
class QueryBatch:
    """N validated queries (float64; NaN rows where an optional vector is absent)."""

    source: Path
    query_id: np.ndarray  # (N,) int64, unique
    theta_start: np.ndarray  # (N, 7) rad, within the joint limits
    goal_xyz: np.ndarray  # (N, 3) m, cube centre
    goal_quat: np.ndarray  # (N, 4) xyzw, unit
    obstacle_xyz: np.ndarray  # (N, 3) m; NaN where there is no obstacle
    obstacle_quat: np.ndarray  # (N, 4) xyzw unit; NaN where there is no obstacle
    has_obstacle: np.ndarray  # (N,) bool
    theta_goal: np.ndarray  # (N, 7) rad; NaN where it is to be computed by IK
    has_theta_goal: np.ndarray  # (N,) bool

    def __len__(self) -> int:
        return len(self.query_id)

    def where(self, i: int) -> str:
        """``"<file>: row i (query_id q)"`` for one-line error messages."""
        return f"{self.source}: row {i} (query_id {int(self.query_id[i])})"


# ---------------------------------------------------------------------------------------- reading
def _read_table(path: Path) -> pa.Table:
    if not path.exists():
        raise ArtifactError(f"{path}: query file not found")
    if not path.is_file():
        raise ArtifactError(f"{path}: is not a file; pass one query Parquet file")
    try:
        return pq.read_table(path)
    except Exception as exc:
        reason = "no Parquet footer" if "magic bytes" in str(exc) else type(exc).__name__
        raise ArtifactError(
            f"{path}: not a readable Parquet file ({reason}); write it with pyarrow or DataFrame.to_parquet"
        ) from None


def _check_columns(path: Path, schema: pa.Schema) -> None:
    names = [n for n in schema.names if not _PANDAS_INDEX.match(n)]
    extra = [n for n in names if n not in QUERY_SCHEMA.names]
    if extra:
        raise ArtifactError(
            f"{path}: unexpected column {extra[0]!r}; query columns are {', '.join(QUERY_SCHEMA.names)}"
        )
    missing = [n for n in QUERY_SCHEMA.names if n not in names and n not in OPTIONAL_COLUMNS]
    if missing:
        raise ArtifactError(f"{path}: missing column {missing[0]!r} (see docs/PLANNING.md)")
    if len(set(names)) != len(names):
        raise ArtifactError(f"{path}: duplicate column names")


def _check_type(path: Path, name: str, t: pa.DataType, size: int, nullable: bool, empty: bool) -> None:
    if pa.types.is_null(t) and (nullable or empty):
        return  # pandas writes an all-None (or empty) object column as type null
    ok_list = pa.types.is_list(t) or pa.types.is_large_list(t) or pa.types.is_fixed_size_list(t)
    if not ok_list or not pa.types.is_floating(t.value_type):
        raise ArtifactError(f"{path}: column {name} has type {t}, expected fixed_size_list<double>[{size}]")
    if pa.types.is_fixed_size_list(t) and t.list_size != size:
        raise ArtifactError(f"{path}: column {name} holds {t.list_size} values per row, expected {size}")


def _query_ids(path: Path, col: pa.ChunkedArray) -> np.ndarray:
    if len(col) == 0 and pa.types.is_null(col.type):
        return np.zeros(0, dtype=np.int64)  # an empty pandas object column
    if not pa.types.is_integer(col.type):
        raise ArtifactError(f"{path}: column query_id has type {col.type}, expected int64")
    if col.null_count:
        row = int(np.flatnonzero(np.asarray(col.is_null()))[0])
        raise ArtifactError(f"{path}: row {row}: query_id is null")
    try:
        ids = np.asarray(col.cast(pa.int64()).to_numpy(), dtype=np.int64)
    except pa.ArrowInvalid:
        raise ArtifactError(f"{path}: column query_id does not fit int64") from None
    uniq, counts = np.unique(ids, return_counts=True)
    if np.any(counts > 1):
        dup = int(uniq[counts > 1][0])
        raise ArtifactError(f"{path}: query_id {dup} appears more than once; query ids must be unique")
    return ids


def _vectors(path: Path, name: str, values: list, size: int, nullable: bool, ids: np.ndarray) -> np.ndarray:
    """Python rows -> (N, size) float64, NaN rows for nulls; sizes, nulls and finiteness checked."""
    out = np.full((len(values), size), np.nan)
    for i, v in enumerate(values):
        where = f"{path}: row {i} (query_id {int(ids[i])})"
        if v is None:
            if not nullable:
                raise ArtifactError(f"{where}: {name} is null; it is required")
            continue
        if len(v) != size:
            raise ArtifactError(f"{where}: {name} has {len(v)} values, expected {size}")
        if any(x is None for x in v):
            raise ArtifactError(f"{where}: {name} holds a null element; give all {size} values")
        row = np.asarray(v, dtype=np.float64)
        if not np.all(np.isfinite(row)):
            raise ArtifactError(f"{where}: {name} holds NaN/inf values; give finite numbers")
        out[i] = row
    return out


def read_queries(path: str | Path, lower: np.ndarray, upper: np.ndarray) -> QueryBatch:
    """Read and validate a query file; ``lower``/``upper`` (7,) are the joint limits (rad).

    Every problem is a one-line :class:`ArtifactError` naming the file, the row and the problem.
    Not checked here (needs the robot): IK of the goal and FK of a given ``theta_goal``.
    """
    path = Path(path)
    table = _read_table(path)
    _check_columns(path, table.schema)
    for name, (size, nullable) in VECTOR_COLUMNS.items():
        if name in table.schema.names:
            _check_type(path, name, table.schema.field(name).type, size, nullable, table.num_rows == 0)
    ids = _query_ids(path, table["query_id"])
    n = len(ids)
    cols: dict[str, np.ndarray] = {}
    for name, (size, nullable) in VECTOR_COLUMNS.items():
        values = table[name].to_pylist() if name in table.schema.names else [None] * n
        cols[name] = _vectors(path, name, values, size, nullable, ids)
    has_obs = ~np.isnan(cols["obstacle_xyz"][:, 0])
    has_obs_q = ~np.isnan(cols["obstacle_quat"][:, 0])
    batch = QueryBatch(
        source=path,
        query_id=ids,
        has_obstacle=has_obs,
        has_theta_goal=~np.isnan(cols["theta_goal"][:, 0]),
        **cols,
    )
    for i in range(n):
        if has_obs[i] != has_obs_q[i]:
            given, other = (
                ("obstacle_xyz", "obstacle_quat") if has_obs[i] else ("obstacle_quat", "obstacle_xyz")
            )
            raise ArtifactError(
                f"{batch.where(i)}: {given} is given but {other} is null; give both or neither"
            )
    for name in QUAT_COLUMNS:
        norm = np.linalg.norm(cols[name], axis=1)
        bad = np.flatnonzero(~np.isnan(norm) & (np.abs(norm - 1.0) > QUAT_TOL))
        if len(bad):
            i = int(bad[0])
            raise ArtifactError(
                f"{batch.where(i)}: {name} has norm {norm[i]:.6g}, expected a unit quaternion xyzw "
                f"(tolerance {QUAT_TOL:g})"
            )
        cols[name] /= norm[:, None]  # in place (the batch holds these arrays): exactly unit, NaN stays NaN
    for name in ("theta_start", "theta_goal"):
        _check_limits(batch, name, cols[name], np.asarray(lower), np.asarray(upper))
    for name in ("goal_xyz", "obstacle_xyz"):  # far outside the workspace the TM gives NaN plans
        with np.errstate(invalid="ignore"):
            far = np.flatnonzero(np.abs(cols[name]).max(axis=1) > MAX_COORD_M)  # NaN rows compare False
        if len(far):
            raise ArtifactError(
                f"{batch.where(int(far[0]))}: {name} lies beyond {MAX_COORD_M:g} m of the base"
            )
    return batch


def _check_limits(
    batch: QueryBatch, name: str, theta: np.ndarray, lower: np.ndarray, upper: np.ndarray
) -> None:
    with np.errstate(invalid="ignore"):
        bad = (theta < lower) | (theta > upper)  # NaN rows compare False
    if bad.any():
        i, j = (int(x) for x in np.argwhere(bad)[0])
        raise ArtifactError(
            f"{batch.where(i)}: {name}[{j}] = {theta[i, j]:.6g} rad is outside the joint limits "
            f"[{lower[j]:.4g}, {upper[j]:.4g}]"
        )


# ---------------------------------------------------------------------------------------- writing
def _fixed(rows: Sequence[np.ndarray | None], n: int) -> pa.Array:
    return pa.array(
        [None if r is None else np.asarray(r, dtype=np.float64).reshape(n).tolist() for r in rows], _vec(n)
    )


def queries_table(rows: Sequence[dict]) -> pa.Table:
    """Arrow table (QUERY_SCHEMA) from query dicts; obstacle and theta_goal may be None or absent."""
    cols = [pa.array([int(r["query_id"]) for r in rows], pa.int64())]
    for name, (size, _) in VECTOR_COLUMNS.items():
        cols.append(_fixed([r.get(name) for r in rows], size))
    return pa.Table.from_arrays(cols, schema=QUERY_SCHEMA)


def write_queries(path: str | Path, rows: Sequence[dict]) -> Path:
    """Write a query file atomically (fixed writer options: same rows, same bytes)."""
    table = queries_table(rows)
    return atomic_write(
        Path(path),
        lambda tmp: pq.write_table(
            table, tmp, compression="zstd", use_dictionary=False, write_statistics=False
        ),
    )


def make_queries_from_dataset(
    trajectories_path: str | Path, out_path: str | Path, n: int | None = None
) -> int:
    """Write the first ``n`` (all if None) trajectories of a trajectories dataset as a query file.

    ``query_id`` = ``traj_id``; the dataset's ``theta_goal`` is passed through. Returns the count.
    """
    from neuroplan.data.schema import read_theta_goal, read_trajectories

    trajectories_path = Path(trajectories_path)
    traj = read_trajectories(trajectories_path)
    theta_goal = read_theta_goal(trajectories_path)
    k = len(traj) if n is None else max(0, min(int(n), len(traj)))
    s0, _ = traj.endpoints() if len(traj) else (np.zeros((0, 29)), None)
    rows = []
    for i in range(k):
        s = s0[i]
        obs = bool(has_obstacle(s))
        rows.append(
            {
                "query_id": int(traj.traj_id[i]),
                "theta_start": s[STATE["theta"].slice],
                "goal_xyz": s[STATE["g_xyz"].slice],
                "goal_quat": s[STATE["g_R"].slice],
                "obstacle_xyz": s[STATE["o_xyz"].slice] if obs else None,
                "obstacle_quat": s[STATE["o_R"].slice] if obs else None,
                "theta_goal": theta_goal[i],
            }
        )
    write_queries(out_path, rows)
    return k


__all__ = [
    "QUAT_TOL",
    "QUERY_SCHEMA",
    "QueryBatch",
    "make_queries_from_dataset",
    "queries_table",
    "read_queries",
    "write_queries",
]
