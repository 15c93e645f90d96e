"""The report lists the variants params define, never whatever the folders on disk hold: DVC never
deletes a removed ``foreach`` item's outputs, so a dropped variant's files stay behind."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from neuroplan.config import PAPER_FAMILY, Params, params_from_dict, profile_params
from neuroplan.errors import ArtifactError
from neuroplan.evaluation.timing import model_dirs
from neuroplan.pipeline.report_stage import geometric_frame, table2_frame


def _eval_json(c: float) -> dict:
    sim = {"cfg": {"obstacle": {"episodes": 2, "c": c}}}
    return {"sim": sim, "hybrid": {"sim": sim}, "geometric": {"obstacle/len": c, "obstacle/n": 2}}


def _families(p: Params) -> dict[str, str]:
    return {name: v.family for name, v in p.variants.items()}  # as stages/report.py passes them


def test_a_removed_variant_leaves_the_report(tmp_path: Path, project_root: Path) -> None:
    user = tmp_path / "variants.yaml"
    user.write_text("TM7: {n_gru: 1, d_gru: 24, rectify_epochs: 2}\n")
    with_tm7 = params_from_dict(profile_params(project_root / "profiles", "tiny", user))
    user.write_text("{}\n")
    without = params_from_dict(profile_params(project_root / "profiles", "tiny", user))
    eval_dir = tmp_path / "eval"
    eval_dir.mkdir()
    for i, name in enumerate(with_tm7.variants):  # every variant evaluated once, TM7 included
        (eval_dir / f"{name}.json").write_text(json.dumps(_eval_json(float(i))))
    (eval_dir / "baselines").mkdir()
    (eval_dir / "baselines" / PAPER_FAMILY).with_suffix(".json").write_text(
        json.dumps({"rrt_connect": {"sim": _eval_json(0.0)["sim"]}})
    )
    listed = set(table2_frame(eval_dir, _families(with_tm7), PAPER_FAMILY).model)
    assert {"TM7", "TM7+hybrid", "rrt_connect"} <= listed
    listed = set(table2_frame(eval_dir, _families(without), PAPER_FAMILY).model)  # TM7.json is still there
    assert "TM7" not in listed and "TM7+hybrid" not in listed
    assert listed == {*without.variants, *(f"{v}+hybrid" for v in without.variants), "rrt_connect"}
    assert set(geometric_frame(eval_dir, list(without.variants)).variant) == set(without.variants)


def test_timing_and_unscreened_take_the_params_variants(tmp_path: Path) -> None:
    for name in ("TM1", "TM7"):  # TM7: a removed variant's folder
        (tmp_path / name / "final").mkdir(parents=True)
        (tmp_path / name / "final" / "model.pt").write_bytes(b"")
    assert list(model_dirs(tmp_path, ["TM1"])) == ["TM1"]
    with pytest.raises(ArtifactError, match=r"TM2/final/model\.pt: missing"):
        model_dirs(tmp_path, ["TM1", "TM2"])
