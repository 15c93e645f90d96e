"""Ablations: one TM trained from scratch per setting, executed on the fixed obstacle episodes.

A settings file (``ablations.yaml``) lists named settings; each is the params file overridden by its
``params:`` (any section: ``planner``, ``tm``, ``variants``...), one variant whose phases are trained
(in memory, no DVC stage), an optional ``d3_limit`` (train on the first n trajectories of its D3) and
a ``group`` for the learning-curve figure. A setting whose scene, data or planner differ from the
pipeline's gets its own D3, generated once into ``data/ablations/d3-<hash>`` (resumable shards; a
shard is a pure function of its index, so the first n trajectories of a larger D3 *are* the D3 of
size n). Every setting is evaluated on the same episodes: the pipeline's TM test set, Cfg mode,
``episodes`` obstacle setups drawn with ``eval.seed``. The result, with its standard errors, goes to
``<out>/<name>.json`` and to MLflow; the report tabulates the folder.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml

from neuroplan.artifacts import write_json
from neuroplan.config import TM_PHASES, Params, params_from_dict, params_hash, to_dict
from neuroplan.data.schema import read_theta_goal, read_trajectories
from neuroplan.data.tables import Trajectories
from neuroplan.errors import ConfigError
from neuroplan.names import CHECKPOINT
from neuroplan.pipeline.context import StageContext

ABLATION_STAGE = "ablation"
CONTACT_DIR = "contact"  # models/contact: the contact head a `collision_head: contact` setting uses
_SETTING_KEYS = {"variant", "params", "d3_limit", "group"}


@dataclass(frozen=True)
class AblationSetting:
    """One row of the ablation table."""

    name: str
    variant: str
    params: dict = field(default_factory=dict)  # nested overrides of params.yaml
    d3_limit: int | None = None  # first n trajectories of the setting's D3
    group: str = ""  # settings of one group form a learning curve over d3_limit


@dataclass(frozen=True)
class AblationFile:
    settings: dict[str, AblationSetting]
    episodes: int


def load_ablations(path: Path) -> AblationFile:
    """Parse and validate an ablations file; one-line ConfigError on any bad key or value."""
    try:
        raw = yaml.safe_load(Path(path).read_text()) or {}
    except (OSError, yaml.YAMLError) as exc:
        raise ConfigError(f"{path}: cannot read the ablations file ({exc.__class__.__name__})") from None
    unknown = set(raw) - {"episodes", "settings"}
    if unknown or not isinstance(raw.get("settings"), dict):
        raise ConfigError(f"{path}: needs `settings:` (and optionally `episodes:`), got {sorted(raw)}")
    settings = {}
    for name, body in raw["settings"].items():
        if not isinstance(body, dict) or "variant" not in body or set(body) - _SETTING_KEYS:
            raise ConfigError(f"{path}: settings.{name}: keys are {sorted(_SETTING_KEYS)} (variant required)")
        limit = body.get("d3_limit")
        if limit is not None and (not isinstance(limit, int) or limit < 2):
            raise ConfigError(f"{path}: settings.{name}.d3_limit: an integer >= 2, got {limit!r}")
        settings[str(name)] = AblationSetting(
            str(name), str(body["variant"]), body.get("params") or {}, limit, str(body.get("group", ""))
        )
    episodes = raw.get("episodes", 200)
    if not isinstance(episodes, int) or episodes < 1:
        raise ConfigError(f"{path}: episodes: a positive integer, got {episodes!r}")
    return AblationFile(settings, episodes)


def _merge(base: dict, override: dict) -> dict:
    """``override`` onto ``base`` key by key at every depth (unlike a profile, a setting's
    ``variants.TM6.w_col`` changes one key of one variant)."""
    out = dict(base)
    for k, v in override.items():
        out[k] = _merge(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else v
    return out


def setting_params(base: dict, setting: AblationSetting) -> Params:
    """The params of ``setting``: ``base`` (a params.yaml dict) with its overrides, validated."""
    p = params_from_dict(_merge(base, setting.params), f"ablation {setting.name}")
    if setting.variant not in p.variants:
        raise ConfigError(f"ablation {setting.name}: variant {setting.variant!r} is not in variants")
    return p


def _data_key(p: Params) -> str:
    """What a D3 depends on, without its size (so settings differing only in d3_limit share it)."""
    data = dataclasses.replace(p.data, d3_trajectories=0, tm_test_trajectories=0, workers=0)
    return params_hash(p.scene, data, p.planner)


def d3_sources(base: dict, settings: list[AblationSetting], d3_default: Path, root: Path) -> dict:
    """{setting name: (D3 folder, trajectories to generate or 0 = the pipeline's own D3)}.

    The pipeline's D3 serves every setting with the pipeline's scene/data/planner that needs no more
    trajectories than it holds; the others share one folder per data key, sized for the largest.
    """
    pipeline = params_from_dict(base, "params")
    need: dict[str, int] = {}
    out = {}
    for s in settings:
        p = setting_params(base, s)
        n = s.d3_limit or p.data.d3_trajectories
        if _data_key(p) == _data_key(pipeline) and n <= pipeline.data.d3_trajectories:
            out[s.name] = (Path(d3_default), 0)
            continue
        key = _data_key(p)
        need[key] = max(need.get(key, 0), n)
        out[s.name] = (root / f"d3-{key}", key)
    return {k: (d, need[key] if key else 0) for k, (d, key) in out.items()}


def ensure_d3(p: Params, folder: Path, n: int, ctx: StageContext) -> Path:
    """Generate (or resume) ``n`` D3 trajectories with ``p``'s scene/data/planner into ``folder/d3``."""
    from neuroplan.pipeline.data_stages import generate_trajectories

    size = p.data.shard_trajectories
    n = math.ceil(n / size) * size  # whole shards: the first n of a larger D3 are then the same
    data = dataclasses.replace(p.data, d3_trajectories=n, tm_test_trajectories=size)
    outs = {"d3": folder / "d3", "tm_test": folder / "unused_tm_test"}
    generate_trajectories(
        p.scene, data, p.planner, outs, folder / "metrics.json", ctx, folder / "runtime.json"
    )
    return outs["d3"]


def train_setting(p: Params, variant: str, d3: Trajectories, models_dir: Path, ctx: StageContext, emit):
    """Train ``variant``'s phases in order on ``d3``; returns the model and per-phase summaries."""
    from neuroplan.models.checkpoint import load_checkpoint
    from neuroplan.training.rectification import tracking_constants
    from neuroplan.training.tm import new_tm, train_tm_phase

    v = p.variants[variant]
    fm = im = contact = None
    if v.rectify_epochs > 0:
        fm = load_checkpoint(models_dir / "fm" / CHECKPOINT, "fm")
        im = load_checkpoint(models_dir / "im" / CHECKPOINT, "im")
        if v.collision_head == "contact":
            contact = load_checkpoint(models_dir / CONTACT_DIR / CHECKPOINT, "contact")
    model, summaries, offset = new_tm(p.tm, v, d3), {}, 0
    for phase in TM_PHASES:
        epochs = v.phase_epochs(phase)
        if epochs == 0:
            continue
        summaries[phase] = train_tm_phase(
            phase, model, d3, fm, im, p.tm, v, epochs, None, emit, None,
            step_offset=offset, progress=ctx.show_progress, device=ctx.device,
            track=tracking_constants(p.scene, p.eval), contact=contact,
        )  # fmt: skip
        offset += epochs
    return model, summaries


def obstacle_rates(model, test: Trajectories, theta_goal: np.ndarray, p: Params, episodes: int) -> dict:
    """Cfg-mode execution of ``model``'s plans on ``episodes`` fixed obstacle test setups: c%, m%
    with their standard errors ``100 sqrt(p (1 - p) / n)``, and the joint-limit violation rate."""
    from neuroplan.codec import STATE, THETA_LOWER, THETA_UPPER
    from neuroplan.evaluation.execution import execute
    from neuroplan.models.tm_inference import plan
    from neuroplan.pipeline.eval_stages import select_episodes
    from neuroplan.sim import Scene, Setup

    idx = select_episodes(test, episodes, p.eval.seed)["obstacle"]
    s0, sT = test.endpoints()
    pred = plan(model, s0[idx], sT[idx])  # (n, T-1, 29)
    th, ef = STATE["theta"].slice, STATE["ef_xyz"].slice
    outside = ((pred[..., th] < THETA_LOWER) | (pred[..., th] > THETA_UPPER)).any(axis=(1, 2))
    collided = success = 0
    with Scene(p.scene) as scene:
        for k, i in enumerate(idx):
            setup = Setup.from_state(test.states[i][0], theta_goal[i])
            ep = execute(scene, setup, pred[k][:, th], "cfg", p.eval, predicted_xyz=pred[k][:, ef])
            collided, success = collided + ep.collided, success + ep.success
    n = len(idx)

    def rate(k: int) -> tuple[float, float]:
        q = k / n
        return 100 * q, 100 * math.sqrt(q * (1 - q) / n)

    (c, c_se), (m, m_se) = rate(collided), rate(success)
    return {
        "episodes": n,
        "c": c,
        "c_se": c_se,
        "m": m,
        "m_se": m_se,
        "limit_violation": float(outside.mean()),
    }


def run_ablation(
    setting: AblationSetting,
    base: dict,
    d3_dir: Path,
    generate: int,
    tm_test: Path,
    models_dir: Path,
    episodes: int,
    out_dir: Path,
    ctx: StageContext,
) -> dict:
    """Train and evaluate one setting; writes ``out_dir/<name>.json`` and logs an MLflow run."""
    from neuroplan.pipeline.history import History

    p = setting_params(base, setting)
    if generate:
        d3_dir = ensure_d3(p, d3_dir, generate, ctx)
    d3 = read_trajectories(d3_dir)
    n = min(setting.d3_limit or len(d3), len(d3))
    d3 = d3.subset(np.arange(n))
    test = read_trajectories(tm_test)
    with ctx.run(ABLATION_STAGE, variant=setting.name) as run:
        run.set_tags({"ablation_group": setting.group, "ablation_variant": setting.variant})
        run.log_params({"overrides": setting.params, "d3_trajectories": n, "variant": setting.variant})
        history = History(run)
        model, summaries = train_setting(p, setting.variant, d3, models_dir, ctx, history)
        rates = obstacle_rates(model, test, read_theta_goal(tm_test), p, episodes)
        result = {
            "name": setting.name,
            "group": setting.group,
            "variant": setting.variant,
            "overrides": setting.params,
            "d3_trajectories": n,
            **rates,
            "phases": {
                ph: {k: s[k] for k in ("epochs", "final_loss", "final_val_loss", "val_history")}
                for ph, s in summaries.items()
            },
            "variant_config": to_dict(p.variants[setting.variant]),
        }
        write_json(Path(out_dir) / f"{setting.name}.json", result)
        run.log_metrics({f"ablation/{k}": float(v) for k, v in rates.items()})
    return result


__all__ = [
    "AblationFile",
    "AblationSetting",
    "d3_sources",
    "load_ablations",
    "run_ablation",
    "setting_params",
]
