"""Ablation settings: strict parsing, which D3 each setting uses, and the report's table and figure."""

from __future__ import annotations

from pathlib import Path

import pandas as pd
import pytest
import yaml

from neuroplan.errors import ConfigError
from neuroplan.pipeline.ablation import AblationSetting, d3_sources, load_ablations, setting_params
from neuroplan.reporting.ablations import flatten_overrides, plot_learning_curves, render_ablations


@pytest.fixture(scope="module")
def base(project_root: Path) -> dict:
    return yaml.safe_load((project_root / "params.yaml").read_text())


def _write(tmp_path: Path, data: dict) -> Path:
    path = tmp_path / "ablations.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def test_the_committed_ablations_file_is_valid(project_root: Path, base: dict) -> None:
    spec = load_ablations(project_root / "ablations.yaml")
    assert spec.settings and spec.episodes >= 100
    for s in spec.settings.values():
        setting_params(base, s)  # every override is a real, valid params key


@pytest.mark.parametrize(
    "data, match",
    [
        ({"settings": {"a": {"params": {}}}}, "variant required"),
        ({"settings": {"a": {"variant": "TM5", "bogus": 1}}}, "keys are"),
        ({"settings": {"a": {"variant": "TM5", "d3_limit": 1}}}, "d3_limit"),
        ({"episodes": 0, "settings": {"a": {"variant": "TM5"}}}, "episodes"),
        ({"setting": {}}, "needs `settings:`"),
    ],
)
def test_bad_settings_are_one_line_errors(tmp_path: Path, data: dict, match: str) -> None:
    with pytest.raises(ConfigError, match=match):
        load_ablations(_write(tmp_path, data))


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("settings:\n  a: {variant: TM5}\n  a: {variant: TM1}\n", "duplicate key 'a' \\(line 3\\)"),
        ("settings:\n  ../up: {variant: TM5}\n", "no path separators"),
        ("settings:\n  a/b: {variant: TM5}\n", "no path separators"),
        ("settings:\n  .hidden: {variant: TM5}\n", "no path separators"),
        ("- a\n- b\n", "needs `settings:`.*got list"),
    ],
)
def test_duplicate_and_path_like_names_are_one_line_errors(tmp_path: Path, text: str, match: str) -> None:
    """A duplicate name ran only the last setting; ``../x`` wrote outside ``--out``."""
    path = tmp_path / "ablations.yaml"
    path.write_text(text)
    with pytest.raises(ConfigError, match=match) as exc:
        load_ablations(path)
    assert "\n" not in str(exc.value)


def test_a_non_utf8_ablations_file_is_one_line(tmp_path: Path) -> None:
    path = tmp_path / "ablations.yaml"
    path.write_bytes("settings:\n  caf\u00e9: {variant: TM5}\n".encode("latin-1"))
    with pytest.raises(ConfigError, match="not UTF-8 text"):
        load_ablations(path)


def test_bad_override_names_the_setting(base: dict) -> None:
    with pytest.raises(ConfigError, match=r"planner\.margn"):
        setting_params(base, AblationSetting("x", "TM5", {"planner": {"margn": 0.1}}))
    with pytest.raises(ConfigError, match="variant 'TM9'"):
        setting_params(base, AblationSetting("x", "TM9"))


def test_settings_share_a_d3_unless_the_data_differs(base: dict, tmp_path: Path) -> None:
    n_pipeline = base["data"]["d3_trajectories"]
    settings = [
        AblationSetting("same", "TM5"),
        AblationSetting("small", "TM5", d3_limit=n_pipeline // 2),
        AblationSetting("big", "TM5", d3_limit=3 * n_pipeline),
        AblationSetting("bigger", "TM5", d3_limit=4 * n_pipeline),
        AblationSetting("margin", "TM5", {"planner": {"margin": 0.07}}),
        AblationSetting("tm_only", "TM5", {"tm": {"lr": 3e-4}}),
    ]
    src = d3_sources(base, settings, tmp_path / "d3", tmp_path / "abl")
    for name in ("same", "small", "tm_only"):
        assert src[name] == (tmp_path / "d3", 0), name  # the pipeline's own D3
    assert src["big"] == src["bigger"] == (src["big"][0], 4 * n_pipeline)  # one folder, sized for both
    assert src["margin"][0] != src["big"][0] and src["margin"][1] == n_pipeline


def test_table_and_learning_curve(tmp_path: Path) -> None:
    assert flatten_overrides({"planner": {"margin": 0.06}, "tm": {"lr": 0.001}}) == (
        "planner.margin=0.06, tm.lr=0.001"
    )
    frame = pd.DataFrame(
        [
            dict(name=f"n{n}", group="d3_scale", variant="TM5", overrides="", d3_trajectories=n, episodes=200,
                 c=c, c_se=3.0, m=100 - c, m_se=3.0)
            for n, c in ((1200, 50.0), (4000, 30.0))
        ]
        + [dict(name="tm6", group="", variant="TM6", overrides="variants.TM6.w_col=5", d3_trajectories=1200,
                episodes=200, c=20.0, c_se=2.8, m=70.0, m_se=3.2)]
    )  # fmt: skip
    r = render_ablations(frame)
    assert "| n4000 | TM5 | -- | 4,000 | 200 | 30.0 ± 3.0 | 70.0 ± 3.0 |" in r.markdown
    assert r.latex.count("\\\\") == 4 and "tm6" in r.csv
    png = plot_learning_curves(frame, tmp_path / "lc.png")
    assert png is not None and png.read_bytes()[:4] == b"\x89PNG"
    assert plot_learning_curves(frame[frame["group"] == ""], tmp_path / "none.png") is None
