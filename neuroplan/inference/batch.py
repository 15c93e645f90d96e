"""Batch planning with a trained trajectory model (SPEC §8): query Parquet in, plan Parquet out.

:func:`plan_queries` reads and validates a query file (:mod:`neuroplan.inference.queries`), builds each
query's start state ``s_0`` and goal state ``s_T`` (29) with the codec, using a
:class:`neuroplan.sim.Scene` for FK and -- where a query gives no ``theta_goal`` -- IK of the
magnet-down pose just above the cube, runs the TM in batches and writes one row per predicted
waypoint (:data:`PLAN_SCHEMA`, long format) atomically. Formats and errors: ``docs/PLANNING.md``.

pybullet stays under :mod:`neuroplan.sim`: the scene is imported inside the functions that need it.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
from rich.progress import Progress

from neuroplan.artifacts import atomic_write
from neuroplan.codec import STATE, encode_state
from neuroplan.config import PlannerConfig, SceneConfig, to_dict
from neuroplan.errors import ArtifactError, NeuroplanError
from neuroplan.evaluation.hybrid import CHECKER_MODE
from neuroplan.inference.queries import QueryBatch, read_queries

if TYPE_CHECKING:
    from neuroplan.sim import Scene

PLAN_SCHEMA_VERSION = 2  # 2: status and solved_by columns (neuroplan plan --verify)
PLAN_KIND = "neuroplan-plans"
METADATA_KEY = b"neuroplan"
PLAN_SCHEMA = pa.schema(
    [
        pa.field("query_id", pa.int64(), nullable=False),
        pa.field("waypoint", pa.int32(), nullable=False),
        pa.field("theta", pa.list_(pa.float64(), 7), nullable=False),
        pa.field("ef_xyz", pa.list_(pa.float64(), 3), nullable=False),
        pa.field("mgt", pa.float64(), nullable=False),
        pa.field("status", pa.string(), nullable=False),
        pa.field("solved_by", pa.string(), nullable=True),
    ]
)
UNVERIFIED = "unverified"  # status of every row of a plan file written without --verify


def query_states(
    scene: Scene, batch: QueryBatch, progress: bool = False
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(s0 (N, 29), sT (N, 29), theta_goal (N, 7))`` of validated queries.

    ``s_0``: ``theta_start`` with its FK, magnet off. ``s_T``: :meth:`Scene.goal_state` (``theta_goal``
    with its FK, magnet on, cube at its pose). A given ``theta_goal`` must put the EE point within
    ``magnet_radius`` of the cube centre; a missing one is solved by
    :func:`neuroplan.sim.sampling.goal_configuration`.
    """
    from neuroplan.sim import Setup
    from neuroplan.sim.sampling import goal_configuration

    n = len(batch)
    s0, sT, theta_goal = np.empty((n, 29)), np.empty((n, 29)), np.empty((n, 7))
    radius = scene.cfg.magnet_radius
    with Progress(disable=not progress, transient=True) as bar:
        task = bar.add_task("query states (FK/IK)", total=n)
        for i in range(n):
            obs_xyz = batch.obstacle_xyz[i] if batch.has_obstacle[i] else None
            obs_q = batch.obstacle_quat[i] if batch.has_obstacle[i] else None
            if batch.has_theta_goal[i]:
                tg = batch.theta_goal[i]
                ee, _ = scene.fk(tg)
                dist = float(np.linalg.norm(ee - batch.goal_xyz[i]))
                if dist > radius:
                    raise ArtifactError(
                        f"{batch.where(i)}: theta_goal puts the end effector {dist:.3f} m from the cube "
                        f"centre (more than magnet_radius {radius:g} m); fix it or leave it null to use IK"
                    )
            else:
                tg = goal_configuration(scene, batch.goal_xyz[i])
                if tg is None:
                    raise ArtifactError(
                        f"{batch.where(i)}: IK found no magnet-down configuration above goal_xyz "
                        f"{np.round(batch.goal_xyz[i], 4).tolist()}; move the cube within reach or give "
                        "theta_goal"
                    )
            ef_xyz, ef_q = scene.fk(batch.theta_start[i])
            s0[i] = encode_state(
                batch.theta_start[i], 0.0, ef_xyz, ef_q, batch.goal_xyz[i], batch.goal_quat[i], obs_xyz, obs_q
            )
            setup = Setup(batch.theta_start[i], batch.goal_xyz[i], batch.goal_quat[i], obs_xyz, obs_q, tg)
            sT[i] = scene.goal_state(setup)
            theta_goal[i] = tg
            bar.advance(task)
    return s0, sT, theta_goal


def rows_table(
    query_id: np.ndarray,
    waypoint: np.ndarray,
    theta: np.ndarray,
    ef_xyz: np.ndarray,
    mgt: np.ndarray,
    status: list[str],
    solved_by: list[str | None],
    metadata: dict,
) -> pa.Table:
    """PLAN_SCHEMA table from R rows: ids (R,), waypoint (R,), theta (R, 7), ef_xyz (R, 3), mgt (R,)."""

    def fixed(x: np.ndarray, width: int) -> pa.Array:
        vals = np.ascontiguousarray(x, dtype=np.float64).reshape(-1)
        return pa.FixedSizeListArray.from_arrays(pa.array(vals, pa.float64()), width)

    cols = [
        pa.array(np.asarray(query_id, np.int64), pa.int64()),
        pa.array(np.asarray(waypoint, np.int32), pa.int32()),
        fixed(theta, 7),
        fixed(ef_xyz, 3),
        pa.array(np.ascontiguousarray(mgt, dtype=np.float64), pa.float64()),
        pa.array(status, pa.string()),
        pa.array(solved_by, pa.string()),
    ]
    meta = {METADATA_KEY: json.dumps(metadata, sort_keys=True).encode()}
    return pa.Table.from_arrays(cols, schema=PLAN_SCHEMA.with_metadata(meta))


def plans_table(query_id: np.ndarray, pred: np.ndarray, metadata: dict) -> pa.Table:
    """Long-format plan table (PLAN_SCHEMA) from ``pred`` (N, T-1, 29) (mgt as probability), every
    row ``status`` "unverified" (the TM's raw prediction)."""
    n, k, _ = pred.shape
    flat = pred.reshape(n * k, pred.shape[-1])
    return rows_table(
        np.repeat(np.asarray(query_id, np.int64), k),
        np.tile(np.arange(k, dtype=np.int32), n),
        flat[:, STATE["theta"].slice],
        flat[:, STATE["ef_xyz"].slice],
        flat[:, STATE["mgt"].start],
        [UNVERIFIED] * (n * k),
        [None] * (n * k),
        metadata,
    )


def plan_metadata(path: str | Path) -> dict:
    """The ``neuroplan`` metadata of a plan file (model, model_config, n_timesteps, ...)."""
    path = Path(path)
    try:
        raw = pq.read_schema(path).metadata or {}
        return json.loads(raw[METADATA_KEY])
    except Exception:
        raise ArtifactError(f"{path}: not a neuroplan plan file (no readable metadata)") from None


VERIFIED_STATUSES = (
    "ok_proposal",
    "ok_repaired",
    "ok_rrt",
    "invalid_start",
    "invalid_goal",
    "timeout",
    "failed",
)
SOLVED_BY = ("proposal", "repair", "rrt")


def _row_problem(status: str, by: str | None, theta: np.ndarray, allowed: tuple[str, ...]) -> str | None:
    """What is wrong with one plan row (``theta`` (7,)), or None."""
    if status not in allowed:
        return f"status {status!r} is not one of {', '.join(allowed)}"
    ok = status.startswith("ok")
    if (by in SOLVED_BY) != ok:
        return f"solved_by {by!r} does not fit status {status!r}"
    if ok and not np.all(np.isfinite(theta)):
        return "a solved query's row holds NaN/inf"
    if status in VERIFIED_STATUSES and not ok and not np.all(np.isnan(theta)):
        return "a failed query's row holds a configuration; it must be NaN"
    return None


def read_plans(path: str | Path) -> pa.Table:
    """A plan file, validated: schema (:data:`PLAN_SCHEMA`), kind, schema version, and the
    ``status`` / ``solved_by`` columns (known values; a solved query has finite rows and its solving
    step, a failed one a single NaN row and no ``solved_by``). One-line :class:`ArtifactError`."""
    path = Path(path)
    meta = plan_metadata(path)
    if meta.get("kind") != PLAN_KIND or meta.get("schema_version") != PLAN_SCHEMA_VERSION:
        raise ArtifactError(
            f"{path}: plan file kind {meta.get('kind')!r} version {meta.get('schema_version')!r}; this code "
            f"reads {PLAN_KIND!r} version {PLAN_SCHEMA_VERSION}: plan the queries again"
        )
    table = pq.read_table(path)
    if table.schema.remove_metadata() != PLAN_SCHEMA:
        raise ArtifactError(f"{path}: columns do not match the plan schema (docs/PLANNING.md)")
    status = np.asarray(table["status"].to_pylist(), dtype=object)
    solved = np.asarray(table["solved_by"].to_pylist(), dtype=object)
    theta = np.asarray(table["theta"].to_pylist(), dtype=np.float64).reshape(-1, 7)
    allowed = VERIFIED_STATUSES if meta.get("verified") else (UNVERIFIED,)
    for i in range(len(status)):
        problem = _row_problem(str(status[i]), solved[i], theta[i], allowed)
        if problem:
            raise ArtifactError(f"{path}: row {i} (query_id {table['query_id'][i].as_py()}): {problem}")
    return table


def _predict(model, s0: np.ndarray, sT: np.ndarray, batch_size: int, progress: bool) -> np.ndarray:
    """(N, T-1, 29) TM plans of (N, 29) queries in batches of ``batch_size``."""
    from neuroplan.models.tm_inference import plan

    n = len(s0)
    pred = np.empty((n, model.n_timesteps, 29))
    with Progress(disable=not progress, transient=True) as bar:
        task = bar.add_task("planning", total=n)
        for start in range(0, n, batch_size):
            stop = min(start + batch_size, n)
            pred[start:stop] = plan(model, s0[start:stop], sT[start:stop])
            bar.advance(task, stop - start)
    return pred


def plan_queries(
    model_path: str | Path,
    queries_path: str | Path,
    out_path: str | Path,
    batch_size: int = 256,
    scene_cfg: SceneConfig | None = None,
    device: str | None = None,
    progress: bool = True,
    verify: PlannerConfig | None = None,
    budget: float = 1.0,
) -> int:
    """Plan every query of ``queries_path`` with the TM at ``model_path``; write ``out_path``.

    ``scene_cfg``: the scene the model was trained in (FK/IK use its magnet tool and cube size);
    default :class:`SceneConfig` (the default profile). ``device``: torch device for the TM
    (default CPU). ``verify``: run each TM plan through the verified hybrid planner with this
    RRT-Connect config and ``budget`` s per query (:mod:`neuroplan.inference.verify`). Returns the
    number of queries planned. Every user error is a one-line :class:`NeuroplanError` /
    :class:`ArtifactError`; nothing is written unless all queries are valid.
    """
    from neuroplan.models.tm_inference import load_tm
    from neuroplan.sim import Scene

    if isinstance(batch_size, bool) or not isinstance(batch_size, int) or batch_size < 1:
        raise NeuroplanError(f"batch size must be a positive integer, got {batch_size!r}")
    model_path, queries_path, out_path = Path(model_path), Path(queries_path), Path(out_path)
    scene_cfg = scene_cfg or SceneConfig()
    model = load_tm(model_path)
    if device is not None:
        model.to(device)
    with Scene(scene_cfg) as scene:
        batch = read_queries(queries_path, scene.lower, scene.upper)
        s0, sT, theta_goal = query_states(scene, batch, progress)
        n, k = len(batch), model.n_timesteps
        pred = _predict(model, s0, sT, batch_size, progress)
        if not np.all(np.isfinite(pred)):
            raise ArtifactError(
                f"{model_path}: the model produced non-finite plans; the checkpoint is broken"
            )
        if verify is not None:
            from neuroplan.inference.verify import verified_rows

            rows = verified_rows(
                scene, batch, theta_goal, pred[..., STATE["theta"].slice], verify, budget, 0, progress
            )
    metadata = {
        "schema_version": PLAN_SCHEMA_VERSION,
        "kind": PLAN_KIND,
        "model": str(model_path),
        "model_config": model.config(),
        "n_timesteps": k,
        "n_queries": n,
        "queries": str(queries_path),
        "scene_config": to_dict(scene_cfg),
        "verified": verify is not None,
    }
    if verify is None:
        table = plans_table(batch.query_id, pred, metadata)
    else:
        metadata |= {"planner_config": to_dict(verify), "budget_s": budget, "checker": CHECKER_MODE}
        table = rows_table(*rows.arrays(), rows.status, rows.solved_by, metadata)
    atomic_write(
        out_path,
        lambda tmp: pq.write_table(
            table, tmp, compression="zstd", use_dictionary=False, write_statistics=False
        ),
    )
    return n


__all__ = [
    "PLAN_SCHEMA",
    "plan_metadata",
    "plan_queries",
    "plans_table",
    "query_states",
    "read_plans",
    "rows_table",
]
