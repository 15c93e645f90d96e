"""Planning-time stage: every TM (single and batched), RRT-Connect and interpolation, one run."""

from __future__ import annotations

from pathlib import Path

from neuroplan.artifacts import atomic_write
from neuroplan.config import EvalConfig, PlannerConfig, SceneConfig
from neuroplan.data.schema import read_theta_goal, read_trajectories
from neuroplan.errors import ArtifactError
from neuroplan.evaluation.timing import model_dirs, row, time_calls, time_tm, timing_frame


def timing_stage(
    tm_root: Path,
    tm_test_path: Path,
    scene_cfg: SceneConfig,
    planner_cfg: PlannerConfig,
    eval_cfg: EvalConfig,
    out_csv: Path,
):
    """Write the timing table (CSV columns planner, kind, median_ms, p95_ms, max_ms, n)."""
    from neuroplan.data.trajectories import expert_waypoints
    from neuroplan.models.tm_inference import load_tm
    from neuroplan.planning import interpolate
    from neuroplan.sim import Scene, Setup

    test = read_trajectories(tm_test_path)
    theta_goal = read_theta_goal(tm_test_path)
    s0, sT = test.endpoints()
    n = min(eval_cfg.timing_queries, len(test))
    models = model_dirs(tm_root)
    if not models:
        raise ArtifactError(f"{tm_root}: no */final/model.pt checkpoints; train the trajectory models first")
    rows = []
    for name, path in models.items():
        rows += time_tm(name, load_tm(path), s0, sT, n, eval_cfg.batch_size)
    setups = [Setup.from_state(test.states[i][0], theta_goal[i]) for i in range(n)]
    with Scene(scene_cfg) as scene:

        def rrt(i: int) -> None:
            scene.load_setup(setups[i])
            expert_waypoints(scene, setups[i], planner_cfg, eval_cfg.seed + i)

        rows.append(row("rrt_connect", "single", time_calls(rrt, n)))
    rows.append(
        row(
            "interpolation",
            "single",
            time_calls(
                lambda i: interpolate(setups[i].theta0, setups[i].theta_goal, dq_max=scene_cfg.dq_max), n
            ),
        )
    )
    frame = timing_frame(rows)
    atomic_write(Path(out_csv), lambda tmp: frame.to_csv(tmp, index=False, float_format="%.4g"))
    return frame
