"""Ablations: settings of one TM trained from scratch, and the data each needs.

A settings file (``ablations.yaml``) lists named settings; each is the params file overridden by its
``params:`` (any section: ``scene``, ``planner``, ``tm``, ``variants``...), one variant whose phases
are trained (in memory, no DVC stage), an optional ``d3_limit`` (train on the first n trajectories of
its D3), ``seeds`` (one training per ``tm.seed``; default: the params' own), ``test`` (the scene
families, ``scene.obstacle_placement``, whose TM test sets it is evaluated on; default: its own) and
a ``group`` for the learning-curve figure. Data is generated once per *data key* (scene, data and
planner without the sizes) into ``data/ablations/<key>/{d3,tm_test}`` (resumable shards; a shard is
a pure function of its index, so the first n trajectories of a larger D3 *are* the D3 of size n).
The pipeline's own D3 and TM test set serve every setting whose key is the pipeline's. A test set
depends only on the family: every setting evaluated on family f meets the same episodes (the
pipeline's params with that placement), whatever its own planner or data. Training and evaluation
are in :mod:`neuroplan.pipeline.ablation_run`.
"""

from __future__ import annotations

import dataclasses
import math
import re
from dataclasses import dataclass, field
from pathlib import Path

from neuroplan.config import OBSTACLE_PLACEMENTS, Params, params_from_dict, params_hash, read_yaml
from neuroplan.errors import ConfigError
from neuroplan.pipeline.context import StageContext

ABLATION_STAGE = "ablation"
_SETTING_KEYS = {"variant", "params", "d3_limit", "group", "seeds", "test", "contact_model"}
# The folder under --models holding the head a `collision_head: contact` variant weighs: the contact
# head (train_contact stage), a distance head (`neuroplan train-distance`) or the FM (its collision
# head); its checkpoint says which. Along a path every head reads the query's box (the collision
# term's anchoring, neuroplan/training/query_box.py).
CONTACT_MODELS = ("contact", "distance", "distance_hinge", "fm")
# A setting's name is its result's file name (<out>/<name>.json) and its MLflow variant tag.
SETTING_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.+-]*")


@dataclass(frozen=True)
class AblationSetting:
    """One row of the ablation table."""

    name: str
    variant: str
    params: dict = field(default_factory=dict)  # nested overrides of params.yaml
    d3_limit: int | None = None  # first n trajectories of the setting's D3
    group: str = ""  # settings of one group form a learning curve over d3_limit
    seeds: tuple[int, ...] = ()  # tm.seed of each training; () = the params' own
    test: tuple[str, ...] = ()  # scene families evaluated on; () = the setting's own
    contact_model: str = "contact"  # the --models folder of its contact/distance head


@dataclass(frozen=True)
class AblationFile:
    settings: dict[str, AblationSetting]
    episodes: int


def load_ablations(path: Path) -> AblationFile:
    """Parse and validate an ablations file; one-line ConfigError on any bad key or value."""
    raw = read_yaml(path) or {}
    if (
        not isinstance(raw, dict)
        or set(raw) - {"episodes", "settings"}
        or not isinstance(raw.get("settings"), dict)
    ):
        got = sorted(raw) if isinstance(raw, dict) else type(raw).__name__
        raise ConfigError(f"{path}: needs `settings:` (and optionally `episodes:`), got {got}")
    settings = {}
    for name, body in raw["settings"].items():
        if not SETTING_NAME.fullmatch(str(name)):
            raise ConfigError(
                f"{path}: settings.{name}: a setting name is a file name (letters, digits, _ . + -), "
                "no path separators"
            )
        if not isinstance(body, dict) or "variant" not in body or set(body) - _SETTING_KEYS:
            raise ConfigError(f"{path}: settings.{name}: keys are {sorted(_SETTING_KEYS)} (variant required)")
        contact_model = body.get("contact_model", "contact")
        if contact_model not in CONTACT_MODELS:
            raise ConfigError(
                f"{path}: settings.{name}.contact_model: one of {', '.join(CONTACT_MODELS)}, "
                f"got {contact_model!r}"
            )
        limit = body.get("d3_limit")
        if limit is not None and (not isinstance(limit, int) or limit < 2):
            raise ConfigError(f"{path}: settings.{name}.d3_limit: an integer >= 2, got {limit!r}")
        settings[str(name)] = AblationSetting(
            str(name), str(body["variant"]), body.get("params") or {}, limit, str(body.get("group", "")),
            _int_list(path, name, "seeds", body.get("seeds", [])),
            _family_list(path, name, body.get("test", [])), contact_model,
        )  # fmt: skip
    episodes = raw.get("episodes", 200)
    if not isinstance(episodes, int) or episodes < 1:
        raise ConfigError(f"{path}: episodes: a positive integer, got {episodes!r}")
    return AblationFile(settings, episodes)


def _int_list(path: Path, name: str, key: str, value) -> tuple[int, ...]:
    if not isinstance(value, list) or not all(isinstance(v, int) and v >= 0 for v in value):
        raise ConfigError(f"{path}: settings.{name}.{key}: a list of integers >= 0, got {value!r}")
    if len(set(value)) != len(value):
        raise ConfigError(f"{path}: settings.{name}.{key}: {value!r} repeats a value")
    return tuple(value)


def _family_list(path: Path, name: str, value) -> tuple[str, ...]:
    families = OBSTACLE_PLACEMENTS
    if not isinstance(value, list) or not all(v in families for v in value) or len(set(value)) != len(value):
        raise ConfigError(
            f"{path}: settings.{name}.test: distinct families of {list(families)}, got {value!r}"
        )
    return tuple(value)


def _merge(base: dict, override: dict) -> dict:
    """``override`` onto ``base`` key by key at every depth (unlike a profile, a setting's
    ``variants.TM6.w_col`` changes one key of one variant)."""
    out = dict(base)
    for k, v in override.items():
        out[k] = _merge(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else v
    return out


def setting_params(base: dict, setting: AblationSetting) -> Params:
    """The params of ``setting``: ``base`` (a params.yaml dict) with its overrides, validated.

    The scene family is the variant's own (TM6A trains on ``anywhere``, as in the pipeline) unless
    the setting sets ``scene.obstacle_placement`` itself.
    """
    p = params_from_dict(_merge(base, setting.params), f"ablation {setting.name}")
    if setting.variant not in p.variants:
        raise ConfigError(f"ablation {setting.name}: variant {setting.variant!r} is not in variants")
    if "obstacle_placement" not in setting.params.get("scene", {}):
        p = with_family(p, p.variants[setting.variant].family)
    return p


def _data_key(p: Params) -> str:
    """What a D3 depends on, without its size (so settings differing only in d3_limit share it)."""
    data = dataclasses.replace(p.data, d3_trajectories=0, tm_test_trajectories=0, workers=0)
    return params_hash(p.scene, data, p.planner)


def with_family(p: Params, family: str) -> Params:
    """``p`` with the scene family (obstacle placement) ``family``."""
    return dataclasses.replace(p, scene=p.scene.for_family(family))


@dataclass(frozen=True)
class SettingData:
    """Where one setting's data lives: its D3 and the TM test set of each family it is tested on."""

    d3: Path
    tests: dict[str, Path]  # family -> TM test set folder
    train_family: str


@dataclass(frozen=True)
class DataPlan:
    """Data to generate once for a data key: ``d3`` and ``tm_test`` trajectories with ``params``."""

    folder: Path
    params: Params
    d3: int
    tm_test: int


def data_sources(
    base: dict, settings: list[AblationSetting], d3_root: Path, tm_test_root: Path, root: Path
) -> tuple[dict[str, SettingData], list[DataPlan]]:
    """Each setting's data, and what to generate for it: nothing where the pipeline's own data of a
    family (``d3_root/<family>``, ``tm_test_root/<family>``) has the setting's data key."""
    pipeline = params_from_dict(base, "params")
    home = {_data_key(with_family(pipeline, f)): f for f in pipeline.families}
    need: dict[str, list] = {}  # key -> [params, d3 trajectories, test trajectories]

    def plan(q: Params, d3: int, test: int) -> Path:
        key = _data_key(q)
        entry = need.setdefault(key, [q, 0, 0])
        entry[1], entry[2] = max(entry[1], d3), max(entry[2], test)
        return root / key

    out = {}
    for s in settings:
        p = setting_params(base, s)
        n = s.d3_limit or p.data.d3_trajectories
        own = home.get(_data_key(p)) if n <= pipeline.data.d3_trajectories else None
        d3 = Path(d3_root) / own if own else plan(p, n, 0) / "d3"
        tests = {}
        for family in s.test or (p.scene.obstacle_placement,):
            q = with_family(pipeline, family)
            ours = home.get(_data_key(q))
            tests[family] = (
                Path(tm_test_root) / ours if ours else plan(q, 0, q.data.tm_test_trajectories) / "tm_test"
            )
        out[s.name] = SettingData(d3, tests, p.scene.obstacle_placement)
    plans = [DataPlan(root / key, q, d3, test) for key, (q, d3, test) in need.items()]
    return out, plans


def ensure_data(plan: DataPlan, ctx: StageContext) -> None:
    """Generate (or resume) ``plan``'s D3 and TM test set into ``plan.folder/{d3,tm_test}``.

    Whole shards (at least one of each): the first n of a larger D3 are then the same trajectories.
    """
    from neuroplan.pipeline.data_stages import generate_trajectories

    p, size = plan.params, plan.params.data.shard_trajectories
    data = dataclasses.replace(
        p.data,
        d3_trajectories=max(1, math.ceil(plan.d3 / size)) * size,
        tm_test_trajectories=max(2, plan.tm_test),
    )
    outs = {"d3": plan.folder / "d3", "tm_test": plan.folder / "tm_test"}
    generate_trajectories(
        p.scene, data, p.planner, outs, plan.folder / "metrics.json", ctx, plan.folder / "runtime.json"
    )


__all__ = [
    "AblationFile",
    "AblationSetting",
    "DataPlan",
    "SettingData",
    "data_sources",
    "ensure_data",
    "load_ablations",
    "setting_params",
    "with_family",
]
