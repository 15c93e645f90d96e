"""Session fixtures: the tiny-profile datasets, generated once with real PyBullet into a temp dir."""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

import pytest

from neuroplan.config import (
    DataConfig,
    Params,
    PlannerConfig,
    SceneConfig,
    TrackingConfig,
    params_from_dict,
    profile_params,
)
from neuroplan.pipeline.context import StageContext
from neuroplan.pipeline.data_stages import generate_trajectories, generate_transitions

PROJECT = Path(__file__).resolve().parents[3]
TRANSITION_SETS = ("d1", "d2", "test")
TRAJECTORY_SETS = ("d3", "tm_test")


@dataclass(frozen=True)
class TinyData:
    """Where the tiny datasets live and the configs that made them."""

    root: Path
    scene: SceneConfig
    data: DataConfig
    planner: PlannerConfig
    transition_metrics: dict
    trajectory_metrics: dict

    def outs(self, names: tuple[str, ...], root: Path | None = None) -> dict[str, Path]:
        return {n: (root or self.root) / n for n in names}


def tiny_params() -> Params:
    """The tiny profile (profiles/tiny.yaml over the defaults), one worker process."""
    p = params_from_dict(profile_params(PROJECT / "profiles", "tiny"), source="profile tiny")
    return replace(p, data=replace(p.data, workers=1))


def make_ctx(project_dir: Path, workers: int = 1, executor: str = "local") -> StageContext:
    """A stage context that logs nowhere (no MLflow) and draws no progress bars."""
    return StageContext(
        TrackingConfig(enabled=False),
        None,
        project_dir,
        "test",
        workers=workers,
        show_progress=False,
        executor=executor,
    )


def gen_transitions(p: Params, root: Path, workers: int = 1, executor: str = "local") -> dict:
    data = replace(p.data, workers=workers)
    outs = {n: root / n for n in TRANSITION_SETS}
    ctx = make_ctx(root, workers, executor)
    return generate_transitions(p.scene, data, outs, root / "transitions.json", ctx)


def gen_trajectories(p: Params, root: Path, workers: int = 1, executor: str = "local") -> dict:
    data = replace(p.data, workers=workers)
    outs = {n: root / n for n in TRAJECTORY_SETS}
    ctx = make_ctx(root, workers, executor)
    return generate_trajectories(p.scene, data, p.planner, outs, root / "trajectories.json", ctx)


class Gen:
    """Generation helpers handed to tests (conftest modules are not imported by tests)."""

    transition_sets = TRANSITION_SETS
    trajectory_sets = TRAJECTORY_SETS
    transitions = staticmethod(gen_transitions)
    trajectories = staticmethod(gen_trajectories)
    ctx = staticmethod(make_ctx)


@pytest.fixture(scope="session")
def gen() -> type[Gen]:
    return Gen


@pytest.fixture(scope="session")
def tiny() -> Params:
    return tiny_params()


@pytest.fixture(scope="session")
def tiny_data(tmp_path_factory: pytest.TempPathFactory, tiny: Params) -> TinyData:
    root = tmp_path_factory.mktemp("tiny_data")
    tm = gen_transitions(tiny, root)
    jm = gen_trajectories(tiny, root)
    return TinyData(root, tiny.scene, tiny.data, tiny.planner, tm, jm)


@pytest.fixture(scope="session")
def transitions(tiny_data: TinyData) -> dict:
    from neuroplan.data.schema import read_transitions

    return {n: read_transitions(tiny_data.root / n) for n in TRANSITION_SETS}


@pytest.fixture(scope="session")
def trajectories(tiny_data: TinyData) -> dict:
    from neuroplan.data.schema import read_trajectories

    return {n: read_trajectories(tiny_data.root / n) for n in TRAJECTORY_SETS}


@pytest.fixture(scope="session")
def raw_tables(tiny_data: TinyData) -> dict:
    """Every dataset as one pyarrow table (all columns, incl. collided/step not in Transitions)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    out = {}
    for n in TRANSITION_SETS + TRAJECTORY_SETS:
        files = sorted((tiny_data.root / n).glob("part-*.parquet"))
        out[n] = pa.concat_tables([pq.read_table(f).replace_schema_metadata(None) for f in files])
    return out
