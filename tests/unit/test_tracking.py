"""MLflow tracking against a throw-away sqlite store in tmp_path."""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import pytest

from neuroplan.artifacts import file_sha256
from neuroplan.config import TrackingConfig
from neuroplan.errors import NeuroplanError
from neuroplan.tracking import (
    default_tracking_uri,
    find_run,
    flatten_params,
    log_to_model_run,
    start_phase_run,
    start_run,
)


@pytest.fixture(scope="module")
def store(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """One sqlite store for the module: creating its schema costs seconds, so it is paid once."""
    return tmp_path_factory.mktemp("mlflow_project")


def _client(project: Path):
    from mlflow.tracking import MlflowClient

    return MlflowClient(tracking_uri=default_tracking_uri(project))


def test_flatten_params_nests_lists_and_truncates() -> None:
    flat = flatten_params(
        {"tm": {"lr": 0.001, "priors": {"angle": 1.0}}, "r": [0.45, 0.75], "long": "x" * 9000, "empty": {}}
    )
    assert flat["tm.lr"] == "0.001"
    assert flat["tm.priors.angle"] == "1.0"
    assert flat["r"] == "[0.45, 0.75]"
    assert flat["empty"] == "{}"
    assert len(flat["long"]) == 6000 and flat["long"].endswith("...")


def test_start_run_logs_params_metrics_tags_artifacts(store: Path, tmp_path: Path) -> None:
    cfg = TrackingConfig(experiment="neuroplan-test")
    art = tmp_path / "fig.txt"
    art.write_text("hello")
    with start_run(cfg, "train_tm", "TM1", "abc123", "deadbeef", None, store) as run:
        assert run.enabled
        run.log_params({"tm": {"lr": 1e-3}, "variant": {"n_gru": 1}})
        for epoch in range(3):
            run.log_metrics({"loss": 1.0 / (epoch + 1), "bad": float("nan"), "worse": math.inf}, step=epoch)
        run.log_metrics({"TM1+hybrid/success": 0.5})  # "+" is not a valid MLflow name character
        run.set_tags({"extra": "yes", "skipped": None})
        run.log_artifact(art)
        run.log_artifact(tmp_path / "missing.png")  # a warning, not an error
        run_id = run.run_id
    assert (store / "mlflow.db").is_file()
    client = _client(store)
    got = client.get_run(run_id)
    assert got.info.status == "FINISHED"
    assert got.data.params == {"tm.lr": "0.001", "variant.n_gru": "1"}
    assert got.data.metrics["loss"] == pytest.approx(1 / 3)
    assert "bad" not in got.data.metrics and "worse" not in got.data.metrics
    assert got.data.metrics["TM1_hybrid/success"] == 0.5  # the whole batch would fail unmended
    history = client.get_metric_history(run_id, "loss")
    assert [m.step for m in history] == [0, 1, 2]
    tags = got.data.tags
    assert (tags["stage"], tags["variant"], tags["git_commit"], tags["params_hash"]) == (
        "train_tm",
        "TM1",
        "deadbeef",
        "abc123",
    )
    assert tags["extra"] == "yes" and "skipped" not in tags
    assert [a.path for a in client.list_artifacts(run_id)] == ["fig.txt"]
    assert (store / "mlartifacts").is_dir()

    assert find_run(cfg, {"stage": "train_tm", "variant": "TM1"}, None, store) == run_id
    assert find_run(cfg, {"stage": "train_tm", "variant": "TM9"}, None, store) is None


def test_failed_stage_marks_run_failed(store: Path) -> None:
    cfg = TrackingConfig(experiment="neuroplan-failures")
    with pytest.raises(RuntimeError), start_run(cfg, "train_fm", None, "h", None, None, store) as run:
        raise RuntimeError("boom")
    assert _client(store).get_run(run.run_id).info.status == "FAILED"


def test_disabled_tracking_is_a_noop(tmp_path: Path) -> None:
    cfg = TrackingConfig(enabled=False)
    with start_run(cfg, "train_fm", None, "h", None, None, tmp_path) as run:
        assert not run.enabled and run.run_id is None
        run.log_params({"a": {"b": 1}})
        run.log_metrics({"loss": 1.0}, step=0)
        run.set_tags({"x": "y"})
        run.log_artifact(tmp_path / "nothing")
    with start_phase_run(cfg, "train_tm", "TM1", "priors", "ab", "h", None, None, tmp_path) as run:
        run.record_model(tmp_path / "nothing")  # not even read
    with log_to_model_run(cfg, "evaluate_tm", "TM1", "ab", "h", None, None, tmp_path) as (variant, run):
        variant.log_metrics({"c_cfg_obs": 1.0})
    assert find_run(cfg, {"stage": "x"}, None, tmp_path) is None
    assert list(tmp_path.iterdir()) == []


def test_unusable_store_is_one_line_error(tmp_path: Path) -> None:
    cfg = TrackingConfig()
    with (
        pytest.raises(NeuroplanError, match=r"tracking\.enabled: false") as exc,
        start_run(cfg, "s", None, "h", None, "nosuchscheme://nowhere", tmp_path),
    ):
        pass
    assert "\n" not in str(exc.value)


def test_import_is_cheap() -> None:
    code = "import sys, neuroplan.tracking; assert 'mlflow' not in sys.modules"
    subprocess.run([__import__("sys").executable, "-c", code], check=True)


def test_table2_run_metrics_keys_follow_names() -> None:
    from neuroplan.names import MODES, SETUPS, SIM_METRIC_KEYS
    from neuroplan.tracking import MODE_SHORT, RUN_METRICS, SETUP_SHORT, table2_run_metrics

    assert tuple(MODE_SHORT) == MODES and tuple(SETUP_SHORT) == SETUPS
    assert set(RUN_METRICS) == {SIM_METRIC_KEYS["c%"], SIM_METRIC_KEYS["m%"]}
    sim = {
        m: {s: {"c": i + 10 * j, "m": 50.0 + i, "w": 1.0} for i, s in enumerate(SETUPS)}
        for j, m in enumerate(MODES)
    }
    got = table2_run_metrics(sim, prefix="hyb_")
    assert got == {
        "hyb_c_cfg_free": 0.0, "hyb_m_cfg_free": 50.0, "hyb_c_cfg_obs": 1.0, "hyb_m_cfg_obs": 51.0,
        "hyb_c_ik_free": 10.0, "hyb_m_ik_free": 50.0, "hyb_c_ik_obs": 11.0, "hyb_m_ik_obs": 51.0,
    }  # fmt: skip


def test_timing_run_metrics_pick_the_variants_rows() -> None:
    import pandas as pd

    from neuroplan.tracking import timing_run_metrics

    frame = pd.DataFrame(
        {
            "planner": ["TM1", "TM1", "TM10", "TM1+hybrid", "rrt_connect"],
            "kind": ["single", "batched/200", "single", "single", "single"],
            "median_ms": [0.9, 0.07, 5.0, 5.7, 15.6],
        }
    )
    assert timing_run_metrics(frame, "TM1") == {"ms_tm": 0.9, "ms_tm_batch": 0.07, "ms_hyb": 5.7}
    assert timing_run_metrics(frame, "TM2") == {}


def _train(cfg: TrackingConfig, store: Path, folder: Path, variant: str, content: bytes) -> tuple[str, Path]:
    """Two phases of ``variant`` whose checkpoints are files with different bytes; returns the variant
    run's id and the last checkpoint."""
    init = None
    for phase in ("supervised", "priors"):
        ckpt = folder / phase / "model.pt"
        ckpt.parent.mkdir(parents=True)
        ckpt.write_bytes(content + phase.encode())
        init_sha = file_sha256(init) if init else None
        with start_phase_run(cfg, "train_tm", variant, phase, init_sha, "p", None, None, store) as run:
            run.log_metrics({"loss": 1.0})
            run.record_model(ckpt)
        init = ckpt
    return run.parent.run_id, init


def test_evaluation_lands_on_the_run_that_produced_the_model(store: Path, tmp_path: Path) -> None:
    cfg = TrackingConfig(experiment="neuroplan-models")
    older, older_ckpt = _train(cfg, store, tmp_path / "a", "TM1", b"first training")
    newer, _ = _train(cfg, store, tmp_path / "b", "TM1", b"second training")
    assert older != newer
    client = _client(store)
    exp = client.get_experiment_by_name("neuroplan-models")
    assert exp.tags["mlflow.experimentKind"] == "custom_model_development"  # the model-training view
    for parent, ckpt_dir in ((older, tmp_path / "a"), (newer, tmp_path / "b")):
        run = client.get_run(parent)
        assert run.info.run_name == "TM1" and run.info.status == "FINISHED"
        assert run.data.tags["model_sha256"] == file_sha256(ckpt_dir / "priors/model.pt")
        children = client.search_runs([exp.experiment_id], f"tags.`mlflow.parentRunId` = '{parent}'")
        assert sorted(c.info.run_name for c in children) == ["TM1 · priors", "TM1 · supervised"]
        assert all(c.info.status == "FINISHED" for c in children)

    # Evaluating the older model: its metrics land on the older run, not the newest TM1 training.
    sha = file_sha256(older_ckpt)
    with log_to_model_run(cfg, "evaluate_tm", "TM1", sha, "e", None, None, store) as (variant, detail):
        variant.log_metrics({"c_cfg_obs": 12.5})
        detail.log_metrics({"sim/cfg/obstacle/c": 12.5})
    assert variant.run_id == older
    assert client.get_run(older).data.metrics["c_cfg_obs"] == 12.5
    assert "c_cfg_obs" not in client.get_run(newer).data.metrics
    assert client.get_run(older).data.tags["evaluate_tm.params_hash"] == "e"
    got = client.get_run(detail.run_id)
    assert got.info.run_name == "TM1 · evaluate_tm" and got.data.tags["mlflow.parentRunId"] == older
    assert got.data.tags["model_sha256"] == sha and got.info.status == "FINISHED"

    # The same bytes under another variant name are not that variant's model.
    with log_to_model_run(cfg, "evaluate_tm", "TM2", sha, "e", None, None, store) as (other, _):
        pass
    assert other.run_id not in (older, newer)

    # A model no run here produced (e.g. restored from another machine's DVC cache): a run of its
    # own, clearly named and tagged with the hash, which the model's next evaluation stage reuses.
    stranger = tmp_path / "restored.pt"
    stranger.write_bytes(b"trained elsewhere")
    foreign = file_sha256(stranger)
    with log_to_model_run(cfg, "evaluate_tm", "TM1", foreign, "e", None, None, store) as (variant, _):
        variant.log_metrics({"c_cfg_obs": 3.0})
    made = client.get_run(variant.run_id)
    assert variant.run_id not in (older, newer)
    assert made.info.run_name == "TM1 (evaluated; no training run)" and made.info.status == "FINISHED"
    assert made.data.tags["model_sha256"] == foreign and made.data.tags["run_kind"] == "variant"
    with log_to_model_run(cfg, "timing", "TM1", foreign, "t", None, None, store, detail=False) as (
        again,
        none,
    ):
        again.log_metrics({"ms_tm": 1.0})
    assert again.run_id == variant.run_id and not none.enabled


def test_a_failed_phase_fails_its_variant_run_until_rerun(store: Path, tmp_path: Path) -> None:
    cfg = TrackingConfig(experiment="neuroplan-phase-failures")
    parent, ckpt = _train(cfg, store, tmp_path, "TM3", b"x")
    sha = file_sha256(ckpt)
    with (
        pytest.raises(RuntimeError),
        start_phase_run(cfg, "train_tm", "TM3", "rectify", sha, "p", None, None, store),
    ):
        raise RuntimeError("boom")
    client = _client(store)
    assert client.get_run(parent).info.status == "FAILED"
    with start_phase_run(cfg, "train_tm", "TM3", "rectify", sha, "p", None, None, store) as run:
        pass  # the rerun continues the same chain
    assert run.parent.run_id == parent and client.get_run(parent).info.status == "FINISHED"
    assert client.get_run(run.run_id).data.tags["init_sha256"] == sha


def test_an_existing_experiment_gets_the_model_training_kind(store: Path) -> None:
    client = _client(store)
    exp_id = client.create_experiment("neuroplan-old")  # as made before the tag existed
    with start_run(TrackingConfig(experiment="neuroplan-old"), "s", None, "h", None, None, store):
        pass
    assert client.get_experiment(exp_id).tags["mlflow.experimentKind"] == "custom_model_development"


_RUN_UNTIL_KILLED = """import sys, time
from pathlib import Path
from neuroplan.config import TrackingConfig
from neuroplan.tracking import start_run
cfg = TrackingConfig(experiment="neuroplan-killed")
with start_run(cfg, "train_fm", None, "h", None, None, Path(sys.argv[1])) as run:
    print(run.run_id, flush=True)
    time.sleep(600)
"""


def test_a_run_of_a_killed_process_is_ended_by_the_next_start(store: Path) -> None:
    """SIGKILL runs no handler: the run stayed RUNNING for ever. The next start of the stage ends it."""
    proc = subprocess.Popen(
        [sys.executable, "-c", _RUN_UNTIL_KILLED, str(store)], stdout=subprocess.PIPE, text=True
    )
    try:
        killed_id = proc.stdout.readline().strip()
    finally:
        proc.kill()
        proc.wait(60)
        proc.stdout.close()
    client = _client(store)
    assert client.get_run(killed_id).info.status == "RUNNING"
    cfg = TrackingConfig(experiment="neuroplan-killed")
    with start_run(cfg, "train_fm", None, "h", None, None, store) as run:
        assert client.get_run(killed_id).info.status == "KILLED"
        assert client.get_run(run.run_id).info.status == "RUNNING"  # the live one is left alone
        with start_run(cfg, "train_fm", None, "h", None, None, store) as nested:
            assert client.get_run(run.run_id).info.status == "RUNNING"  # its process is alive
    assert client.get_run(nested.run_id).info.status == "FINISHED"
