"""MLflow tracking against a throw-away sqlite store in tmp_path."""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import pytest

from neuroplan.config import TrackingConfig
from neuroplan.errors import NeuroplanError
from neuroplan.tracking import default_tracking_uri, find_run, flatten_params, log_to_variant_run, start_run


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

    # The simulator evaluation adds its metrics onto the variant's training run.
    assert find_run(cfg, {"stage": "train_tm", "variant": "TM1"}, None, store) == run_id
    assert find_run(cfg, {"stage": "train_tm", "variant": "TM9"}, None, store) is None
    with log_to_variant_run(cfg, "TM1", "train_tm", "eval_sim", "ffff", None, None, store) as sim:
        assert sim.run_id == run_id
        sim.log_metrics({"sim/cfg/obstacle/c": 14.5})
    again = client.get_run(run_id)
    assert again.data.metrics["sim/cfg/obstacle/c"] == 14.5
    assert again.data.tags["eval_sim.params_hash"] == "ffff"
    assert again.info.status == "FINISHED"

    # Without a training run the metrics still land, in a fresh run of the evaluation stage.
    with log_to_variant_run(cfg, "TM2", "train_tm", "eval_sim", "ffff", None, None, store) as fresh:
        fresh.log_metrics({"sim/cfg/obstacle/c": 20.0})
    assert client.get_run(fresh.run_id).data.tags["stage"] == "eval_sim"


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
    with log_to_variant_run(cfg, "TM1", "train_tm", "eval_sim", "h", None, None, tmp_path) as run:
        run.log_metrics({"c": 1.0})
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
