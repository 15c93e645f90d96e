"""Ablation settings: strict parsing, which D3 each setting uses, and the report's table and figure."""

from __future__ import annotations

from pathlib import Path

import pandas as pd
import pytest
import torch
import yaml

from neuroplan.errors import ConfigError
from neuroplan.pipeline.ablation import AblationSetting, data_sources, load_ablations, setting_params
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
        ({"settings": {"a": {"variant": "TM5", "seeds": [0, 0]}}}, "repeats"),
        ({"settings": {"a": {"variant": "TM5", "seeds": "0"}}}, "seeds"),
        ({"settings": {"a": {"variant": "TM5", "test": ["elsewhere"]}}}, "test"),
        ({"settings": {"a": {"variant": "TM6", "contact_model": "im"}}}, "contact_model: one of"),
        ({"settings": {"a": {"variant": "TM6", "query_box": True}}}, "keys are"),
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


def test_settings_share_data_unless_it_differs(base: dict, tmp_path: Path) -> None:
    n_pipeline = base["data"]["d3_trajectories"]
    n_test = base["data"]["tm_test_trajectories"]
    anywhere = {"scene": {"obstacle_placement": "anywhere"}}
    settings = [
        AblationSetting("same", "TM5"),
        AblationSetting("small", "TM5", d3_limit=n_pipeline // 2),
        AblationSetting("big", "TM5", d3_limit=3 * n_pipeline),
        AblationSetting("bigger", "TM5", d3_limit=4 * n_pipeline),
        AblationSetting("margin", "TM5", {"planner": {"margin": 0.07}}),
        AblationSetting("tm_only", "TM5", {"tm": {"lr": 3e-4}}),
        AblationSetting("cross", "TM5", test=("midpoint", "anywhere")),
        AblationSetting("far", "TM5", anywhere, d3_limit=2 * n_pipeline),
        AblationSetting("far_margin", "TM5", {**anywhere, "planner": {"margin": 0.07}}),
    ]
    src, plans = data_sources(base, settings, tmp_path / "d3", tmp_path / "test", tmp_path / "abl")
    for name in ("same", "small", "tm_only", "margin"):
        assert src[name].tests == {"midpoint": tmp_path / "test/midpoint"}, name  # the pipeline's own
    for name in ("same", "small", "tm_only"):
        assert src[name].d3 == tmp_path / "d3/midpoint", name  # the pipeline's own D3
    assert src["big"].d3 == src["bigger"].d3 != src["margin"].d3
    # Every family of the params has its pipeline data; a family's test set depends on the family only.
    both = {"midpoint": tmp_path / "test/midpoint", "anywhere": tmp_path / "test/anywhere"}
    assert src["cross"].tests == both
    assert src["far"].tests == src["far_margin"].tests == {"anywhere": tmp_path / "test/anywhere"}
    assert (src["far"].train_family, src["same"].train_family) == ("anywhere", "midpoint")
    # A variant of the other family trains on its own family's D3, as in the pipeline, unless the
    # setting names the placement itself.
    own, told = (
        AblationSetting("own", "TM6A"),
        AblationSetting("told", "TM6A", {"scene": {"obstacle_placement": "midpoint"}}),
    )
    fam = data_sources(base, [own, told], tmp_path / "d3", tmp_path / "test", tmp_path / "abl")[0]
    assert (fam["own"].d3, fam["own"].train_family) == (tmp_path / "d3/anywhere", "anywhere")
    assert (fam["told"].d3, fam["told"].train_family) == (tmp_path / "d3/midpoint", "midpoint")
    sizes = {p.folder: (p.d3, p.tm_test) for p in plans}
    assert sizes[src["big"].d3.parent] == (4 * n_pipeline, 0)  # one folder, sized for both
    assert sizes[src["margin"].d3.parent] == (n_pipeline, 0)
    assert sizes[src["far"].d3.parent] == (2 * n_pipeline, 0)  # more than the pipeline's anywhere D3
    assert src["far_margin"].d3.parent != src["far"].d3.parent
    assert len(plans) == 4
    # Without the family in the params' families, its test set is generated once for all settings.
    lone = {**base, "families": ["midpoint"], "variants": {"TM5": base["variants"]["TM5"]}}
    src, plans = data_sources(lone, settings[-3:], tmp_path / "d3", tmp_path / "test", tmp_path / "abl")
    assert src["cross"].tests["anywhere"] == src["far"].tests["anywhere"] != tmp_path / "test/anywhere"
    assert src["far"].tests["anywhere"].name == "tm_test"
    assert {p.tm_test for p in plans} == {0, n_test}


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
    assert "| n4000 | TM5 | -- | 4,000 | 1 | 200 | 30.0 ± 3.0 | 70.0 ± 3.0 |" in r.markdown  # one seed
    assert r.latex.count("\\\\") == 4 and "tm6" in r.csv
    png = plot_learning_curves(frame, tmp_path / "lc.png")
    assert png is not None and png.read_bytes()[:4] == b"\x89PNG"
    assert plot_learning_curves(frame[frame["group"] == ""], tmp_path / "none.png") is None


def test_best_epoch_is_where_the_validation_loss_was_lowest() -> None:
    from neuroplan.pipeline.ablation_run import _best_epoch

    assert _best_epoch([0.5, 0.4, 0.45]) == 1
    assert _best_epoch([0.3, 0.4, 0.35]) == 0  # no epoch beat the start: keep_best returns it
    assert _best_epoch([float("nan"), 0.2, 0.1]) == 2
    assert _best_epoch([]) == 0


def test_a_collision_head_loads_by_the_kind_its_checkpoint_holds(tmp_path: Path) -> None:
    """``contact_model`` names a folder; the checkpoint inside says contact or distance head."""
    from neuroplan.config import SceneConfig, to_dict
    from neuroplan.errors import ArtifactError
    from neuroplan.models.checkpoint import save_checkpoint
    from neuroplan.models.distance import DistanceHead
    from neuroplan.pipeline.ablation_run import load_collision_head

    scene = SceneConfig()
    save_checkpoint(tmp_path / "d.pt", DistanceHead(scene), "distance", {"scene": to_dict(scene)}, {})
    assert isinstance(load_collision_head(tmp_path / "d.pt"), DistanceHead)
    spec = load_ablations(
        _write(tmp_path, {"settings": {"a": {"variant": "TM6", "contact_model": "distance"}}})
    )
    assert spec.settings["a"].contact_model == "distance"
    save_checkpoint(tmp_path / "im.pt", torch.nn.Linear(1, 1), "im", {}, {})
    with pytest.raises(ArtifactError, match="not a contact or distance head or an FM"):
        load_collision_head(tmp_path / "im.pt")
    assert isinstance(load_collision_head(tmp_path / "d.pt", "distance"), DistanceHead)
    from neuroplan.config import VariantConfig
    from neuroplan.pipeline.ablation_run import head_folder

    distance, contact = VariantConfig(collision_head="distance"), VariantConfig(collision_head="contact")
    assert head_folder(distance, "contact") == "distance"  # the default follows the variant's head
    assert head_folder(distance, "distance_hinge") == "distance_hinge"
    assert head_folder(contact, "contact") == "contact"
    save_checkpoint(tmp_path / "fm.pt", torch.nn.Linear(1, 1), "fm", {}, {})
    with pytest.raises(ArtifactError, match="collision_head 'distance' needs a distance head"):
        load_collision_head(tmp_path / "fm.pt", "distance")  # refused before it is built


def test_the_table_names_a_non_default_collision_head_and_a_predicted_box(tmp_path: Path) -> None:
    """A result with a collision term and no `collision_box` was written before the anchoring: it
    read the TM's predicted box unless it said `query_box`; results without the term show neither."""
    import json

    from neuroplan.pipeline.report_stage import ablation_frame

    term = {"variant_config": {"w_col": 5.0}}
    for name, extra in (
        ("a", {}),
        ("b", {"contact_model": "distance", "query_box": True} | term),
        ("c", term),
        ("d", {"collision_box": "query"} | term),
    ):
        body = {"name": name, "overrides": {"tm": {"seed": 1}}, "c": 1.0}
        (tmp_path / f"{name}.json").write_text(json.dumps(body | extra))
    frame = ablation_frame(tmp_path).set_index("name")
    assert frame.loc["a", "overrides"] == "tm.seed=1"
    assert frame.loc["b", "overrides"] == "contact_model=distance, tm.seed=1"
    assert frame.loc["c", "overrides"] == "collision_box=predicted, tm.seed=1"
    assert frame.loc["d", "overrides"] == "tm.seed=1"
