"""Params validation gaps closed (issue 14 item 6): model widths, non-finite numbers, encodings,
mixed key types, duplicate keys, empty and partial files. Each is one line naming the problem."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml
from typer.testing import CliRunner

from neuroplan.cli import app
from neuroplan.config import Params, load_params, params_from_dict, to_dict
from neuroplan.errors import ConfigError

BAD = [
    ("negative-width", {"fm": {"trunk": [-8]}}, "fm.trunk: expected a non-empty list of positive integer"),
    ("zero-width", {"fm": {"trunk": [0]}}, "fm.trunk"),
    ("empty-widths", {"im": {"hidden": []}}, "im.hidden"),
    ("fractional-width", {"im": {"hidden": [64.5, 64]}}, "im.hidden"),
    ("float-width", {"fm": {"trunk": [64.0]}}, "fm.trunk"),
    ("huge-trunk", {"fm": {"trunk": [1099511627776]}}, "fm.trunk: width 1099511627776 is above the limit"),
    ("huge-hidden", {"im": {"hidden": [64, 16385]}}, "im.hidden: width 16385"),
    ("huge-head", {"fm": {"head_hidden": 1 << 40}}, "fm.head_hidden"),
    ("huge-shared", {"tm": {"d_shared": 1 << 40}}, "tm.d_shared"),
    (
        "huge-gru",
        {"variants": {"TM1": {"n_gru": 1, "d_gru": 1 << 40, "rectify_epochs": 1}}},
        "variants.TM1.d_gru",
    ),
    ("inf-force", {"scene": {"motor_force": float("inf")}}, "scene.motor_force: inf is not a finite number"),
    ("nan-weight", {"tm": {"w_goal": float("nan")}}, "tm.w_goal"),
    ("inf-in-list", {"scene": {"goal_radius": [0.4, float("inf")]}}, "scene.goal_radius"),
    ("mixed-unknown-keys", {"scene": {1: 2, "foo": 3}}, "unknown key"),
]


@pytest.mark.parametrize(("data", "needle"), [(d, n) for _, d, n in BAD], ids=[i for i, _, _ in BAD])
def test_bad_values_one_line(data: dict, needle: str) -> None:
    with pytest.raises(ConfigError) as info:
        params_from_dict(data)
    assert needle in str(info.value) and "\n" not in str(info.value)


def _full() -> dict:
    return to_dict(Params())


def _write(path: Path, data: dict | str | bytes) -> Path:
    if isinstance(data, bytes):
        path.write_bytes(data)
    else:
        path.write_text(data if isinstance(data, str) else yaml.safe_dump(data, sort_keys=False))
    return path


def test_full_file_loads(tmp_path: Path) -> None:
    assert load_params(_write(tmp_path / "p.yaml", _full())) == params_from_dict(_full())


@pytest.mark.parametrize(
    ("content", "needle"),
    [
        (b"scene:\n  dq_max: 0.1\n\xff\xfe\n", "not UTF-8"),
        ("", "empty"),
        ("# only a comment\n", "empty"),
        ("scene:\n  dq_max: 0.1\n  dq_max: 0.2\n", "duplicate key 'dq_max'"),
        ("scene:\n  dq_max: 0.05\n", "missing"),
    ],
    ids=["non-utf8", "empty", "comment-only", "duplicate-key", "partial"],
)
def test_bad_files_one_line(tmp_path: Path, content, needle: str) -> None:
    path = _write(tmp_path / "p.yaml", content)
    with pytest.raises(ConfigError) as info:
        load_params(path)
    msg = str(info.value)
    assert needle in msg and str(path) in msg and "\n" not in msg
    result = CliRunner().invoke(app, ["check", "--params", str(path)])
    assert result.exit_code == 1 and "Traceback" not in result.output
    assert result.stderr.strip().count("\n") == 0 and result.stderr.startswith("error:")


@pytest.mark.parametrize("drop", ["variants", "tm.priors", "data.d3_trajectories", "tracking"])
def test_left_out_key_is_named(tmp_path: Path, drop: str) -> None:
    """Without this, a profile that leaves out ``variants`` trained the 80-epoch default variants."""
    data = _full()
    *parents, last = drop.split(".")
    node = data
    for key in parents:
        node = node[key]
    del node[last]
    with pytest.raises(ConfigError, match=rf"key {drop} missing"):
        load_params(_write(tmp_path / "p.yaml", data))


def test_hand_added_variant_may_use_defaults(tmp_path: Path) -> None:
    data = _full()
    data["variants"]["TM7"] = {"n_gru": 1, "d_gru": 128, "prior_epochs": 5, "rectify_epochs": 20}  # README
    assert load_params(_write(tmp_path / "p.yaml", data)).variants["TM7"].d_gru == 128


def test_check_refuses_a_huge_layer_width(tmp_path: Path) -> None:
    """``fm.trunk: [1099511627776]`` passed ``check``, then training died in a torch traceback."""
    data = _full()
    data["fm"]["trunk"] = [1099511627776]
    result = CliRunner().invoke(app, ["check", "--params", str(_write(tmp_path / "p.yaml", data))])
    assert result.exit_code == 1 and "Traceback" not in result.output
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and "fm.trunk: width 1099511627776 is above the limit of 16384" in lines[0]
