"""Strict params validation: every bad input is one ConfigError line naming the key (SPEC §9)."""

from __future__ import annotations

import subprocess
from dataclasses import replace
from pathlib import Path

import pytest
import yaml
from typer.testing import CliRunner

from neuroplan.cli import app
from neuroplan.config import USER_VARIANTS, load_params, params_from_dict, profile_params, to_dict
from neuroplan.errors import ConfigError

BAD = [
    # (id, params dict, text the message must contain)
    ("unknown-top", {"foo": 1}, "foo: unknown key"),
    ("unknown-nested", {"fm": {"train": {"lrr": 0.1}}}, "fm.train.lrr: unknown key"),
    ("misspelled-section", {"scnee": {"dq_max": 0.1}}, "scnee: unknown key"),
    ("unknown-variant-key", {"variants": {"TM1": {"rectify_epochs": 1, "lr": 1}}}, "variants.TM1.lr"),
    ("str-for-float", {"scene": {"dq_max": "0.1"}}, "scene.dq_max: expected float"),
    ("float-for-int", {"data": {"seed": 1.5}}, "data.seed: expected int"),
    ("bool-for-int", {"data": {"workers": True}}, "data.workers: expected int"),
    ("str-for-bool", {"tm": {"stop_gradient": "yes"}}, "tm.stop_gradient: expected true/false"),
    ("section-not-mapping", {"scene": 3}, "scene: expected a mapping"),
    ("negative-dq-max", {"scene": {"dq_max": -0.1}}, "scene.dq_max: -0.1 is out of range"),
    (
        "fraction-over-one",
        {"data": {"colliding_fraction": 1.5}},
        "data.colliding_fraction: 1.5 is out of range",
    ),
    ("bad-literal", {"fm": {"activation": "sigmoid"}}, "fm.activation: 'sigmoid' is not allowed"),
    ("variant-zero-epochs", {"variants": {"TM1": {"n_gru": 1}}}, "variants.TM1: trains for 0 epochs"),
    ("no-variants", {"variants": {}}, "variants: define at least one"),
    ("unknown-head", {"fm": {"head_weights": {"thetaa": 2.0}}}, "fm.head_weights.thetaa: unknown head"),
    ("head-weight-type", {"fm": {"head_weights": {"theta": "x"}}}, "fm.head_weights.theta: expected float"),
    ("short-list", {"scene": {"goal_radius": [0.5]}}, "scene.goal_radius"),
]


@pytest.mark.parametrize(("data", "needle"), [(d, n) for _, d, n in BAD], ids=[i for i, _, _ in BAD])
def test_bad_params_one_line_naming_the_key(data: dict, needle: str) -> None:
    with pytest.raises(ConfigError) as info:
        params_from_dict(data)
    msg = str(info.value)
    assert needle in msg
    assert "\n" not in msg


def test_valid_overrides_are_typed() -> None:
    p = params_from_dict(
        {"fm": {"head_weights": {"theta": 2}, "train": {"epochs": 5}}, "scene": {"dq_max": 0.05}}
    )
    assert p.fm.head_weights == {"theta": 2}
    assert p.fm.train.epochs == 5 and isinstance(p.fm.train.epochs, int)
    assert p.scene.dq_max == 0.05
    assert isinstance(p.scene.goal_radius, tuple)


def _write(path: Path, text: str) -> Path:
    path.write_text(text)
    return path


def test_load_params_bad_yaml_and_missing_file(tmp_path: Path) -> None:
    bad = _write(tmp_path / "bad.yaml", "scene: [unclosed\n  dq_max: 1\n")
    with pytest.raises(ConfigError, match=r"not valid YAML") as info:
        load_params(bad)
    assert "\n" not in str(info.value) and "bad.yaml" in str(info.value)
    with pytest.raises(ConfigError, match=r"params file not found") as info:
        load_params(tmp_path / "nope.yaml")
    assert "nope.yaml" in str(info.value)


def test_load_params_names_nested_key(tmp_path: Path) -> None:
    path = _write(tmp_path / "p.yaml", "fm:\n  train:\n    lrr: 0.1\n")
    with pytest.raises(ConfigError, match=r"fm\.train\.lrr: unknown key"):
        load_params(path)


@pytest.mark.parametrize(
    "text",
    [
        "fm:\n  train:\n    lrr: 0.1\n",
        "scene:\n  dq_max: -1\n",
        "scene: [unclosed\n",
    ],
    ids=["unknown-key", "out-of-range", "bad-yaml"],
)
def test_cli_check_bad_params_exits_1_one_line(tmp_path: Path, text: str) -> None:
    bad = _write(tmp_path / "bad.yaml", text)
    result = CliRunner().invoke(app, ["check", "--params", str(bad)])
    assert result.exit_code == 1
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error:"), result.stderr
    assert "Traceback" not in result.output


def test_cli_check_subprocess(tmp_path: Path, neuroplan_exe: str, project_root: Path) -> None:
    """The installed console script: a bad file is one ``error:`` line and exit 1; a good one is ok."""
    bad = _write(tmp_path / "bad.yaml", "data:\n  colliding_fraction: 1.5\n")
    out = subprocess.run(
        [neuroplan_exe, "check", "--params", str(bad)], capture_output=True, text=True, timeout=60
    )
    assert out.returncode == 1
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error:") and "data.colliding_fraction" in lines[0]
    good = subprocess.run(
        [neuroplan_exe, "check", "--params", str(project_root / "params.yaml")],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert good.returncode == 0, good.stderr
    assert "ok" in good.stdout


@pytest.mark.parametrize("name", ["default", "tiny", "paper"])
def test_profiles_validate(project_root: Path, name: str) -> None:
    data = profile_params(project_root / "profiles", name)
    p = params_from_dict(data)
    assert set(p.variants) >= {"TM1", "TM2", "TM3", "TM4", "TM5"}


def test_tiny_profile_is_smaller_than_default(project_root: Path) -> None:
    tiny = params_from_dict(profile_params(project_root / "profiles", "tiny"))
    default = params_from_dict(profile_params(project_root / "profiles", "default"))
    assert tiny.data.d1_transitions < default.data.d1_transitions
    assert tiny.eval.episodes < default.eval.episodes


def test_unknown_profile(project_root: Path) -> None:
    with pytest.raises(ConfigError, match=r"profile 'huge' not found.*tiny"):
        profile_params(project_root / "profiles", "huge")


def test_committed_params_yaml_is_the_default_profile(project_root: Path) -> None:
    """params.yaml must never drift from ``neuroplan profile default``."""
    committed = to_dict(load_params(project_root / "params.yaml"))
    user = project_root / USER_VARIANTS
    default = to_dict(params_from_dict(profile_params(project_root / "profiles", "default", user)))
    assert committed == default


def test_added_variant_validates(project_root: Path) -> None:
    data = profile_params(project_root / "profiles", "tiny")
    data["variants"]["TM7"] = {**data["variants"]["TM1"], "d_gru": 24}
    p = params_from_dict(data)
    assert p.variants["TM7"].d_gru == 24
    assert p.variants["TM7"].rectify_epochs == p.variants["TM1"].rectify_epochs


def test_a_profile_overrides_variants_key_by_key(tmp_path: Path) -> None:
    (tmp_path / "short.yaml").write_text("variants:\n  TM1: {rectify_epochs: 3}\n  TM2: null\n")
    p = params_from_dict(profile_params(tmp_path, "short"))
    default = params_from_dict(profile_params(tmp_path, "default"))
    assert p.variants["TM1"] == replace(default.variants["TM1"], rectify_epochs=3)  # the rest kept
    assert "TM2" not in p.variants  # `null` drops a variant
    assert {k: v for k, v in p.variants.items() if k != "TM1"} == {
        k: v for k, v in default.variants.items() if k not in ("TM1", "TM2")
    }


def _profile(project_root: Path, out: Path, user: Path) -> dict:
    args = ["profile", "tiny", "--out", str(out), "--profiles-dir", str(project_root / "profiles")]
    result = CliRunner().invoke(app, [*args, "--variants", str(user)])
    assert result.exit_code == 0, result.output
    return yaml.safe_load(out.read_text())["variants"]


def test_a_variant_added_in_the_user_file_reaches_params_and_goes_with_it(
    tmp_path: Path, project_root: Path
) -> None:
    user = tmp_path / USER_VARIANTS
    user.write_text("TM7: {n_gru: 1, d_gru: 24, rectify_epochs: 2}\nTM5: null\n")
    mine = user.read_bytes()
    variants = _profile(project_root, tmp_path / "params.yaml", user)
    assert variants["TM7"]["d_gru"] == 24 and variants["TM7"]["prior_epochs"] == 0  # defaults filled in
    assert "TM5" not in variants and "TM1" in variants
    assert user.read_bytes() == mine  # no command writes the user's file
    user.write_text("# TM7 removed\n")
    variants = _profile(project_root, tmp_path / "params.yaml", user)
    tiny = profile_params(project_root / "profiles", "tiny")["variants"]
    assert variants == tiny  # back to the profile's own variants


def test_a_bad_user_variants_file_is_one_line(tmp_path: Path, project_root: Path) -> None:
    for text, message in (("- TM7\n", "expected a mapping of variants"), ("TM7: {d_gru: 0}\n", "TM7")):
        (tmp_path / "v.yaml").write_text(text)
        with pytest.raises(ConfigError, match=message):
            profile_params(project_root / "profiles", "tiny", tmp_path / "v.yaml")
    result = CliRunner().invoke(app, ["profile", "tiny", "--variants", str(tmp_path / "none.yaml")])
    assert result.exit_code == 1 and "file not found" in result.output


def test_cli_profile_writes_loadable_file(tmp_path: Path, project_root: Path) -> None:
    out = tmp_path / "params.yaml"
    result = CliRunner().invoke(
        app, ["profile", "tiny", "--out", str(out), "--profiles-dir", str(project_root / "profiles")]
    )
    assert result.exit_code == 0, result.output
    p = load_params(out)
    assert to_dict(p) == to_dict(params_from_dict(profile_params(project_root / "profiles", "tiny")))
    assert yaml.safe_load(out.read_text())["data"]["d1_transitions"] == p.data.d1_transitions


def test_cli_profile_unknown_name_one_line(tmp_path: Path, project_root: Path) -> None:
    result = CliRunner().invoke(
        app,
        [
            "profile",
            "huge",
            "--out",
            str(tmp_path / "p.yaml"),
            "--profiles-dir",
            str(project_root / "profiles"),
        ],
    )
    assert result.exit_code == 1
    assert len(result.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "p.yaml").exists()
