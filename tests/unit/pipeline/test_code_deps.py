"""Every stage's code deps in dvc.yaml are exactly its import closure (no file missing, none extra),
the closure leaves out and does not follow the modules that cannot change an output, and those
modules indeed change no output byte; shards are keyed by their generator's closure."""

from __future__ import annotations

import json
import re
import shutil
from dataclasses import replace
from pathlib import Path

import pytest
from typer.testing import CliRunner

from neuroplan.cli import app
from neuroplan.config import DataConfig, SceneConfig, TrackingConfig
from neuroplan.data.trajectories import generate_trajectory_shard
from neuroplan.data.transitions import generate_transition_shard
from neuroplan.errors import ConfigError
from neuroplan.pipeline.code_deps import NOT_OUTPUT_RELEVANT, closure_hash, code_closure
from neuroplan.pipeline.context import StageContext
from neuroplan.pipeline.data_stages import generate_transitions, shard_sources
from neuroplan.pipeline.dvc_deps import pipeline_stages, stage_deps, stage_target, write_deps

ROOT = Path(__file__).resolve().parents[3]
STAGES = {s.stage: s for s in stage_deps(ROOT)}


@pytest.mark.parametrize("name", sorted(STAGES))
def test_stage_code_deps_are_exactly_its_imports(name: str) -> None:
    s = STAGES[name]
    assert not s.missing and not s.extra, s.message() + " (run: neuroplan deps --write)"


def test_every_stage_with_a_script_is_checked() -> None:
    assert {"transitions", "trajectories", "tm_rectify", "evaluate_tm", "report"} <= set(STAGES)


def test_data_stages_do_not_depend_on_the_hybrid_planner() -> None:
    hybrid = "neuroplan/planning/hybrid.py"
    assert hybrid not in STAGES["transitions"].declared + STAGES["trajectories"].declared
    assert hybrid in STAGES["evaluate_tm"].declared


def _tree(root: Path, files: dict[str, str]) -> Path:
    for rel, text in files.items():
        (root / rel).parent.mkdir(parents=True, exist_ok=True)
        (root / rel).write_text(text)
    return root


def test_the_closure_follows_lazy_typing_and_string_imports(tmp_path: Path) -> None:
    _tree(tmp_path, {
        "neuroplan/__init__.py": "",
        "neuroplan/sub/__init__.py": "if TYPE_CHECKING:\n    from neuroplan.sub.typed import T\n",
        "neuroplan/sub/deep.py": "from . import rel\n",
        "neuroplan/sub/rel.py": "",
        "neuroplan/sub/typed.py": "",
        "neuroplan/named.py": "",
        "neuroplan/lazy.py": "def f():\n    from neuroplan.sub import deep\n    return 'neuroplan.named'\n",
        "neuroplan/unused.py": "",
        "stage.py": "from neuroplan import lazy\n",
    })  # fmt: skip
    files = {p.as_posix() for p in code_closure(tmp_path, tmp_path / "stage.py")}
    assert files == {
        "stage.py", "neuroplan/__init__.py", "neuroplan/lazy.py", "neuroplan/named.py",
        "neuroplan/sub/__init__.py", "neuroplan/sub/deep.py", "neuroplan/sub/rel.py",
        "neuroplan/sub/typed.py",
    }  # fmt: skip


def test_excluded_modules_are_neither_listed_nor_followed(tmp_path: Path) -> None:
    _tree(tmp_path, {
        "neuroplan/__init__.py": "",
        "neuroplan/tracking.py": "import neuroplan.only_via_tracking\n",
        "neuroplan/only_via_tracking.py": "",
        "neuroplan/executor.py": "",
        "stage.py": "import neuroplan.tracking\nfrom neuroplan.executor import X\n",
    })  # fmt: skip
    files = {p.as_posix() for p in code_closure(tmp_path, tmp_path / "stage.py")}
    # The root package is not followed either: neuroplan/__init__.py only re-exports the Planner
    # lazily (docs/DECISIONS.md, "import neuroplan stays light").
    assert files == {"stage.py"}


def test_excluded_modules_bring_nothing_a_stage_does_not_already_depend_on() -> None:
    # Not following an excluded module is safe only if what it imports reaches the stage anyway.
    for s in STAGES.values():
        for excluded in NOT_OUTPUT_RELEVANT:
            reached = {p.as_posix() for p in code_closure(ROOT, ROOT / excluded)} - {excluded}
            assert reached <= set(s.declared), f"{s.stage}: {excluded} imports {reached - set(s.declared)}"


def test_write_fixes_missing_and_extra_deps_and_keeps_the_rest(tmp_path: Path) -> None:
    for name in ("dvc.yaml", "stages", "neuroplan", "pipelines"):
        if (ROOT / name).is_dir():
            shutil.copytree(ROOT / name, tmp_path / name, ignore=shutil.ignore_patterns("__pycache__"))
        else:
            shutil.copy2(ROOT / name, tmp_path / name)
    dvc_yaml = tmp_path / "dvc.yaml"
    original = dvc_yaml.read_text()
    broken = original.replace("      - neuroplan/planning/rrt.py\n", "", 1)  # transitions: missing
    script = re.search(r"\n( +)- stages/trajectories\.py\n", broken)  # a foreach stage: deeper
    broken = broken.replace(script.group(0), f"\n{script.group(1)}- neuroplan{script.group(0)}", 1)
    dvc_yaml.write_text(broken)
    sub = tmp_path / "pipelines/evaluate_tm/dvc.yaml"  # a stage in a pipelines file: missing
    sub_original = sub.read_text()
    sub.write_text(sub_original.replace("        - neuroplan/planning/hybrid.py\n", "", 1))
    wrong = {s.stage: s for s in stage_deps(tmp_path) if s.missing or s.extra}
    assert wrong["transitions"].missing == ["neuroplan/planning/rrt.py"]
    assert wrong["trajectories"].extra == ["neuroplan"]
    assert wrong["evaluate_tm"].missing == ["neuroplan/planning/hybrid.py"]
    assert wrong["evaluate_tm"].message().startswith("pipelines/evaluate_tm/dvc.yaml stage 'evaluate_tm'")
    check = CliRunner().invoke(app, ["deps", "--check", "--project", str(tmp_path)])
    assert check.exit_code == 1
    fix = " (fix: neuroplan deps --write)"
    named = ("transitions", "trajectories", "evaluate_tm")
    assert check.stderr.splitlines() == [wrong[n].message() + fix for n in named]
    assert {s.stage for s in write_deps(tmp_path)} == set(named)
    assert dvc_yaml.read_text() == original  # comments, order and data deps as they were
    assert sub.read_text() == sub_original


def test_stage_targets_name_the_file_dvc_needs() -> None:
    stages = pipeline_stages(ROOT)
    assert stages["report"][0] == ROOT / "dvc.yaml"
    assert stage_target(ROOT, "report") == "report"
    assert stage_target(ROOT, "trajectories@midpoint") == "trajectories@midpoint"
    assert stage_target(ROOT, "evaluate_tm@TM1") == "pipelines/evaluate_tm/dvc.yaml:evaluate_tm@TM1"
    assert stage_target(ROOT, "nonesuch") == "nonesuch"  # DVC's own error names it
    named = "pipelines/evaluate_tm/dvc.yaml:evaluate_tm@TM1"
    assert stage_target(ROOT, named) == named


def test_stage_targets_outside_a_project_are_left_to_dvc(tmp_path: Path) -> None:
    assert stage_target(tmp_path, "evaluate_tm@TM1") == "evaluate_tm@TM1"


def test_a_stage_defined_twice_is_refused(tmp_path: Path) -> None:
    _tree(tmp_path, {
        "dvc.yaml": "stages:\n  report:\n    cmd: echo\n",
        "pipelines/report/dvc.yaml": "stages:\n  report:\n    cmd: echo\n",
    })  # fmt: skip
    with pytest.raises(ConfigError, match="stage 'report' is defined in"):
        pipeline_stages(tmp_path)


def test_tracking_changes_no_output_byte(tmp_path: Path) -> None:
    # The transitions stage logs params and metrics to MLflow; with a real sqlite store and with
    # tracking off it must write the same bytes (the executor's half: test_data_determinism.py).
    data = replace(DataConfig(), shard_transitions=20, d1_transitions=20, d1_steps_per_setup=5,
                   d2_transitions=20, test_transitions=20, workers=1)  # fmt: skip
    written = {}
    for enabled in (True, False):
        root = tmp_path / str(enabled)
        uri = f"sqlite:///{tmp_path / 'mlflow.db'}"
        ctx = StageContext(TrackingConfig(experiment="deps-test", enabled=enabled), uri, root, "h", 1, False)
        outs = {n: root / n for n in ("d1", "d2", "test")}
        generate_transitions(SceneConfig(), data, outs, root / "metrics.json", ctx)
        written[enabled] = {
            p.relative_to(root): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()
        }
    assert (tmp_path / "mlflow.db").is_file()  # the tracked run really logged
    assert len(written[True]) >= 7 and written[True] == written[False]
    assert json.loads(written[True][Path("metrics.json")])["d1"]["transitions"] == 20


def test_shard_hash_follows_only_the_generator_closure(tmp_path: Path) -> None:
    shutil.copytree(ROOT / "neuroplan", tmp_path / "neuroplan", ignore=shutil.ignore_patterns("__pycache__"))
    transitions = shard_sources(generate_transition_shard, tmp_path)
    trajectories = shard_sources(generate_trajectory_shard, tmp_path)

    def hashes() -> tuple[str, str]:
        return closure_hash(tmp_path, *transitions), closure_hash(tmp_path, *trajectories)

    def edit(rel: str) -> None:
        path = tmp_path / "neuroplan" / rel
        path.write_text(path.read_text() + "\n# an edit\n")

    first = hashes()
    assert first == (closure_hash(ROOT, *shard_sources(generate_transition_shard)),
                     closure_hash(ROOT, *shard_sources(generate_trajectory_shard)))  # fmt: skip
    for outside in (
        "planning/hybrid.py",
        "models/tm.py",
        "tracking.py",
        "executor.py",
        "reporting/report.py",
    ):
        edit(outside)
        assert hashes() == first, f"an edit to {outside} discards shards"
    edit("planning/rrt.py")  # the expert: trajectories only
    second = hashes()
    assert second[0] == first[0] and second[1] != first[1]
    edit("sim/scene.py")  # the simulator: both
    third = hashes()
    assert third[0] != second[0] and third[1] != second[1]
    edit("data/shards.py")  # the shard driver (seeds, file layout): both
    assert all(a != b for a, b in zip(hashes(), third, strict=True))


def test_a_file_that_does_not_parse_is_one_line(tmp_path: Path) -> None:
    _tree(
        tmp_path,
        {
            "neuroplan/__init__.py": "",
            "neuroplan/bad.py": "<<<<<<< HEAD\n",
            "stage.py": "import neuroplan.bad\n",
        },
    )
    with pytest.raises(ConfigError, match=r"neuroplan/bad\.py:1: not valid Python"):
        code_closure(tmp_path, tmp_path / "stage.py")
