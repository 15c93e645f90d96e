"""A training phase with no epochs copies its input (neuroplan.pipeline.tm_stages.pass_through_stage)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest

from neuroplan.artifacts import write_meta
from neuroplan.config import SceneConfig, TMConfig, VariantConfig
from neuroplan.models.tm_inference import load_tm, save_tm
from neuroplan.names import CHECKPOINT
from neuroplan.pipeline.model_stages import CHECKPOINT_SCHEMA
from neuroplan.pipeline.tm_stages import pass_through_stage, passes_through
from neuroplan.training.tm import new_tm

ROOT = Path(__file__).resolve().parents[3]
VARIANT = VariantConfig(n_gru=1, d_gru=8, supervised_epochs=3, prior_epochs=0, rectify_epochs=2)
EVAL = {"c": 12.5, "m": 80.0}


@pytest.fixture
def supervised(tmp_path: Path) -> Path:
    """A trained-phase folder: a small TM's model.pt and the meta.json its stage writes."""
    out = tmp_path / "supervised"
    save_tm(out / CHECKPOINT, new_tm(TMConfig(n_timesteps=5, d_shared=8), VARIANT), scene=SceneConfig())
    write_meta(out, CHECKPOINT_SCHEMA, "h", counts={"d3": 8, "epochs": 3}, variant="TMx", phase="supervised",
               eval=EVAL)  # fmt: skip
    return out


def test_only_a_phase_without_epochs_after_another_passes_through() -> None:
    assert passes_through(VARIANT, "priors", has_init=True)
    assert not passes_through(VARIANT, "priors", has_init=False)  # a fresh model needs torch
    assert not passes_through(VARIANT, "supervised", has_init=True)
    assert not passes_through(VARIANT, "rectify", has_init=True)


def test_pass_through_copies_the_checkpoint_and_its_evaluation(supervised: Path, tmp_path: Path) -> None:
    out, hist = tmp_path / "priors", tmp_path / "priors.csv"
    pass_through_stage("priors", "TMx", VARIANT, supervised, out, hist, "h")
    assert (out / CHECKPOINT).read_bytes() == (supervised / CHECKPOINT).read_bytes()
    load_tm(out / CHECKPOINT)  # the content checksum still holds
    meta = json.loads((out / "meta.json").read_text())
    assert meta["phase"] == "priors" and meta["passed_through_from"] == "supervised"
    assert meta["counts"] == {"d3": 8, "epochs": 0} and meta["eval"] == EVAL
    rows = pd.read_csv(hist)
    assert rows.to_dict("records") == [{"epoch": 3, "tm_eval_c": 12.5, "tm_eval_m": 80.0}]  # after supervised
    # A second pass-through names the phase that trained the model, not the copy before it.
    pass_through_stage("rectify", "TMx", VARIANT, out, tmp_path / "final", tmp_path / "r.csv", "h")
    assert json.loads((tmp_path / "final/meta.json").read_text())["passed_through_from"] == "supervised"


def test_the_stage_of_a_pass_through_needs_no_tracking_store(supervised: Path, tmp_path: Path) -> None:
    """A dead MLflow server fails a phase that trains at the preflight, and not one that copies."""
    params = tmp_path / "params.yaml"
    params.write_text((ROOT / "params.yaml").read_text())
    env = {**os.environ, "MLFLOW_TRACKING_URI": "http://127.0.0.1:1", "PYTHONPATH": str(ROOT)}

    def stage(phase: str, init: Path | str) -> subprocess.CompletedProcess:
        args = ["--params", params, "--phase", phase, "--variant", "TM5", "--init", init,
                "--d3", tmp_path / "none", "--tm-test", tmp_path / "none",
                "--out", tmp_path / phase, "--history", tmp_path / f"{phase}.csv"]  # fmt: skip
        cmd = [sys.executable, str(ROOT / "stages/train_tm.py"), *map(str, args)]
        return subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=120)

    copied = stage("priors", supervised)  # TM5 trains no priors epochs on the default profile
    assert copied.returncode == 0, copied.stderr
    assert (tmp_path / "priors" / CHECKPOINT).read_bytes() == (supervised / CHECKPOINT).read_bytes()
    trained = stage("supervised", "none")
    assert trained.returncode == 1 and "MLflow server http://127.0.0.1:1 unreachable" in trained.stderr


def test_a_missing_input_is_a_one_line_error(tmp_path: Path) -> None:
    from neuroplan.errors import ArtifactError

    with pytest.raises(ArtifactError, match=r"model\.pt: missing; run the supervised phase of TMx"):
        pass_through_stage(
            "priors", "TMx", VARIANT, tmp_path / "supervised", tmp_path / "p", tmp_path / "h.csv", "h"
        )
    assert not (tmp_path / "p").exists()  # nothing written


def test_a_distance_variant_without_its_head_fails_before_reading_data(tmp_path: Path) -> None:
    from neuroplan.errors import ConfigError
    from neuroplan.pipeline.tm_stages import train_tm_stage

    variant = VariantConfig(n_gru=1, d_gru=8, rectify_epochs=2, w_col=1.0, collision_head="distance")
    missing = tmp_path / "none"  # never read: the check comes first
    args = (TMConfig(), variant, SceneConfig(), missing, missing, None, missing, missing)
    with pytest.raises(ConfigError, match="collision_head 'distance' needs --distance"):
        train_tm_stage("rectify", "TMx", *args, tmp_path / "out", tmp_path / "h.csv", None)
    contact = VariantConfig(n_gru=1, d_gru=8, rectify_epochs=2, w_col=1.0, collision_head="contact")
    with pytest.raises(ConfigError, match="by `neuroplan ablate` only"):
        train_tm_stage("rectify", "TMx", TMConfig(), contact, *args[2:], tmp_path / "o", tmp_path / "h", None)
