"""The unscreened evaluation set: sampler-only obstacle setups in the trajectory schema, readable,
reproducible; its Table 2 block and the TM+hybrid rows reach the report frame."""

from __future__ import annotations

import io
import json
from pathlib import Path

import numpy as np
import pandas as pd

from neuroplan.config import SceneConfig, TrackingConfig
from neuroplan.data.schema import read_theta_goal, read_trajectories
from neuroplan.names import UNSCREENED
from neuroplan.pipeline.context import StageContext
from neuroplan.pipeline.report_stage import table2_frame
from neuroplan.pipeline.unscreened_data import unscreened_stage
from neuroplan.reporting.reference import load_table2
from neuroplan.reporting.tables import render_table2
from neuroplan.sim import Scene, Setup

CFG = SceneConfig()
REFERENCE = Path(__file__).resolve().parents[3] / "reports" / "reference" / "table2_sim.csv"


def _ctx(root: Path) -> StageContext:
    return StageContext(TrackingConfig(enabled=False), None, root, "test", workers=1, show_progress=False)


def test_unscreened_set_is_sampler_only_and_reproducible(tmp_path: Path, scene: Scene) -> None:
    counts = unscreened_stage(CFG, 6, 3, tmp_path / "a", _ctx(tmp_path))
    unscreened_stage(CFG, 6, 3, tmp_path / "b", _ctx(tmp_path))
    assert counts == {"trajectories": 6, "with_obstacle": 6}
    a, b = (tmp_path / x / "part-00000.parquet" for x in "ab")
    assert a.read_bytes() == b.read_bytes()
    test = read_trajectories(tmp_path / "a")
    theta_goal = read_theta_goal(tmp_path / "a")
    assert len(test) == 6 and np.all(test.has_obstacle) and all(len(s) == 2 for s in test.states)
    meta = json.loads((tmp_path / "a" / "meta.json").read_text())
    assert meta["screened_by_planner"] is False
    for i in range(len(test)):
        setup = Setup.from_state(test.states[i][0], theta_goal[i])
        scene.load_setup(setup)
        assert scene.collision_free(setup.theta0) and scene.collision_free(setup.theta_goal)
        assert np.allclose(test.states[i][1], scene.goal_state(setup))


def _sim(c: float) -> dict:
    vals = {"episodes": 2, "c": c, "m_raw": 50.0, "m": 50.0, "w": 100.0, "r": 1.0, "d_goal": 0.03,
            "s": 0.03, "alpha": 170.0, "d_exec": 0.004}  # fmt: skip
    return vals


def test_hybrid_rows_and_the_unscreened_block_reach_table2(tmp_path: Path) -> None:
    eval_dir = tmp_path / "eval"
    eval_dir.mkdir()
    tm = {"sim": {"cfg": {"obstacle": _sim(40.0)}}, "hybrid": {"sim": {"cfg": {"obstacle": _sim(0.0)}}}}
    (eval_dir / "TM1.json").write_text(json.dumps(tm))
    unscreened = {
        name: {"sim": {"cfg": {UNSCREENED: _sim(c)}}} for name, c in (("TM1", 60.0), ("TM1+hybrid", 0.0))
    }
    (eval_dir / "unscreened.json").write_text(json.dumps(unscreened))
    (eval_dir / "baselines").mkdir()
    (eval_dir / "baselines/anywhere.json").write_text(
        json.dumps({"rrt_connect": {"sim": {"cfg": {"obstacle": _sim(0.0)}}}})
    )
    frame = table2_frame(eval_dir, {"TM1": "midpoint"}, "midpoint")
    assert set(frame[frame.model == "rrt_connect"].family) == {"anywhere"}  # from the file name
    assert set(frame[frame.model != "rrt_connect"].family) == {"midpoint"}
    frame = frame[frame.family == "midpoint"].drop(columns="family")
    c = frame[frame.metric == "c"].set_index(["model", "setup"])["value"]
    assert c[("TM1", "obstacle")] == 40.0 and c[("TM1+hybrid", "obstacle")] == 0.0
    assert c[("TM1", UNSCREENED)] == 60.0 and c[("TM1+hybrid", UNSCREENED)] == 0.0
    rendered = render_table2(frame, load_table2(REFERENCE))
    block = rendered.markdown.split("**Obstacle (unscreened)**")[1]
    assert "| TM1+hybrid | Cfg. | 0.0 |" in block and "paper" not in block and "TM2" not in block
    csv = pd.read_csv(io.StringIO(rendered.csv))
    assert set(csv.setup) == {"no_obstacle", "obstacle", UNSCREENED}
