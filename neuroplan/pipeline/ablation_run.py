"""One ablation setting: a training per seed, each evaluated with the true, another's and no box.

Every (setting, seed) is an independent work item (:class:`SeedJob`, :func:`train_seed`): it trains
the variant's phases on one torch thread from ``tm.seed = seed`` and executes the plans in Cfg mode
on the fixed obstacle episodes of each test family, under the three obstacle-input conditions of
:mod:`neuroplan.evaluation.obstacle_input` (the simulator always holds the true box). The items run
on the stage's executor (local processes or Ray tasks; the same bytes either way, as the item is a
pure function of its arguments on a given machine), and the driver aggregates the seeds
(:func:`neuroplan.evaluation.seeds.seed_summary`), writes ``<out>/<name>.json`` and logs MLflow.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from neuroplan.artifacts import write_json
from neuroplan.config import TM_PHASES, Params, VariantConfig, to_dict
from neuroplan.errors import ArtifactError
from neuroplan.names import CHECKPOINT
from neuroplan.pipeline.ablation import ABLATION_STAGE, AblationSetting, SettingData, setting_params
from neuroplan.pipeline.context import StageContext
from neuroplan.reporting.ablations import COLLISION_BOX

TRUE_BOX = "true"
RATES = ("collided", "success")  # per-episode outcomes -> the rates c% and m%


@dataclass(frozen=True)
class SeedJob:
    """One training of a setting and its evaluation: everything :func:`train_seed` needs."""

    params: Params  # the setting's params, tm.seed already the job's seed
    variant: str
    d3: Path
    d3_limit: int | None
    tests: dict[str, Path]  # family -> TM test set
    models: Path  # folder holding fm/ and im/ (rectified variants)
    episodes: int
    device: str | None
    contact_model: str = "contact"  # models/<this>: the head `collision_head: contact|distance` weighs


def head_folder(variant: VariantConfig, contact_model: str) -> str:
    """The folder under ``--models`` of the head ``variant`` weighs: ``contact_model``, except that a
    ``collision_head: distance`` variant left at the default weighs ``distance/`` (the pipeline's
    ``train_distance`` output; a contact head is no distance head)."""
    default = variant.collision_head == "distance" and contact_model == "contact"
    return "distance" if default else contact_model


def load_collision_head(path: Path, collision_head: str = "contact"):
    """The contact head, distance head or FM at ``path``, whichever kind its checkpoint holds;
    ``collision_head: distance`` (the variant's) accepts only a distance head."""
    from neuroplan.models.checkpoint import load_checkpoint, read_checkpoint
    from neuroplan.models.contact import build_contact
    from neuroplan.models.distance import build_distance

    builders = {"contact": build_contact, "distance": build_distance, "fm": None}  # None: built in
    kind = read_checkpoint(path)["kind"]
    if kind not in builders:
        raise ArtifactError(f"{path}: holds a {kind!r} model, not a contact or distance head or an FM")
    if collision_head == "distance" and kind != "distance":
        raise ArtifactError(f"{path}: a {kind!r} model; collision_head 'distance' needs a distance head")
    return load_checkpoint(path, kind, build=builders[kind])


def train_setting(
    p: Params, variant: str, d3, models_dir: Path, device: str | None, progress: bool,
    contact_model: str = "contact",
):  # fmt: skip
    """Train ``variant``'s phases in order on ``d3``; returns the model and per-phase summaries.
    ``contact_model``: the folder under ``models_dir`` of the head ``collision_head: contact`` or
    ``distance`` weighs."""
    from neuroplan.models.checkpoint import load_checkpoint
    from neuroplan.training.joint_keeping import make_rectifier
    from neuroplan.training.tm import new_tm, train_tm_phase

    v = p.variants[variant]
    fm = im = contact = None
    if v.rectify_epochs > 0:
        fm = load_checkpoint(Path(models_dir) / "fm" / CHECKPOINT, "fm")
        im = load_checkpoint(Path(models_dir) / "im" / CHECKPOINT, "im")
        if v.collision_head != "fm" or v.rectification.startswith("contact_"):
            folder = head_folder(v, contact_model)
            contact = load_collision_head(Path(models_dir) / folder / CHECKPOINT, v.collision_head)
    model, summaries, offset = new_tm(p.tm, v, d3), {}, 0
    for phase in TM_PHASES:
        epochs = v.phase_epochs(phase)
        if epochs == 0:
            continue
        summaries[phase] = train_tm_phase(
            phase, model, d3, fm, im, p.tm, v, epochs, None, None, None,
            step_offset=offset, progress=progress, device=device,
            rectifier=make_rectifier(v, p.scene, p.eval, contact), contact=contact,
        )  # fmt: skip
        offset += epochs
    return model, summaries


def pose_outcomes(model, test_path: Path, p: Params, episodes: int) -> dict:
    """``{condition: {"collided": [bool], "success": [bool], "limit_violation": float}}``: Cfg-mode
    execution against the true box of ``model``'s plans for the fixed obstacle episodes of the TM
    test set at ``test_path``, planned with the true box, another episode's box and no box."""
    from neuroplan.codec import STATE, THETA_LOWER, THETA_UPPER
    from neuroplan.data.schema import read_theta_goal, read_trajectories
    from neuroplan.evaluation.execution import execute
    from neuroplan.evaluation.obstacle_input import CONDITIONS, counterfactual_queries
    from neuroplan.models.tm_inference import plan
    from neuroplan.pipeline.eval_stages import select_episodes
    from neuroplan.sim import Scene, Setup

    test, theta_goal = read_trajectories(test_path), read_theta_goal(test_path)
    idx = select_episodes(test, episodes, p.eval.seed)["obstacle"]
    s0, sT = test.endpoints()
    th, ef = STATE["theta"].slice, STATE["ef_xyz"].slice
    out = {}
    with Scene(p.scene) as scene:
        for condition in CONDITIONS:
            q0, qT = counterfactual_queries(s0, sT, idx, condition)
            pred = plan(model, q0[idx], qT[idx])  # (n, T-1, 29)
            outside = ((pred[..., th] < THETA_LOWER) | (pred[..., th] > THETA_UPPER)).any(axis=(1, 2))
            eps = [
                execute(scene, Setup.from_state(test.states[i][0], theta_goal[i]), pred[k][:, th], "cfg",
                        p.eval, predicted_xyz=pred[k][:, ef])
                for k, i in enumerate(idx)
            ]  # fmt: skip
            out[condition] = {
                "collided": [bool(e.collided) for e in eps],
                "success": [bool(e.success) for e in eps],
                "limit_violation": float(outside.mean()),
            }
    return out


def train_seed(job: SeedJob) -> dict:
    """A work item: train one seed of a setting on one torch thread, evaluate it on every test family."""
    import torch

    from neuroplan.data.schema import read_trajectories

    threads = torch.get_num_threads()
    torch.set_num_threads(1)  # one CPU thread per item: the same floats in any executor
    try:
        d3 = read_trajectories(job.d3)
        d3 = d3.subset(np.arange(min(job.d3_limit or len(d3), len(d3))))
        model, summaries = train_setting(
            job.params, job.variant, d3, job.models, job.device, False, job.contact_model
        )
        families = {f: pose_outcomes(model, path, job.params, job.episodes) for f, path in job.tests.items()}
    finally:
        torch.set_num_threads(threads)
    phases = {
        ph: {k: s[k] for k in ("epochs", "final_loss", "final_val_loss", "val_history")}
        | {"best_epoch": _best_epoch(s["val_history"])}
        for ph, s in summaries.items()
    }
    return {"seed": job.params.tm.seed, "d3_trajectories": len(d3), "phases": phases, "families": families}


def _best_epoch(val_history: list[float]) -> int:
    """The epoch of the lowest validation loss (0: the phase's starting weights). With ``tm.keep_best``
    the phase ends on it, so 0 says the phase returned its start unchanged."""
    losses = np.asarray(val_history, dtype=float)
    return int(np.nanargmin(losses)) if len(losses) and not np.all(np.isnan(losses)) else 0


def _binomial_se(rate: float, n: int) -> float:
    q = rate / 100.0
    return 100.0 * math.sqrt(q * (1.0 - q) / n)


def summarise_seeds(per_seed: list[dict], train_family: str) -> dict:
    """The seeds' aggregate: ``families[f][condition][c|m]`` seed summaries, and the headline rates
    ``c``, ``m`` (true box, the training family, or the first tested) with their standard errors
    (binomial for one seed; the between-seed SD / sqrt(k) for several, which holds the episodes'
    noise too)."""
    from neuroplan.evaluation.seeds import seed_summary

    families = {}
    for family, conditions in per_seed[0]["families"].items():
        families[family] = {
            cond: {
                **{
                    key: seed_summary([np.array(r["families"][family][cond][rate]) for r in per_seed])
                    for key, rate in zip(("c", "m"), RATES, strict=True)
                },
                "limit_violation": float(
                    np.mean([r["families"][family][cond]["limit_violation"] for r in per_seed])
                ),
            }
            for cond in conditions
        }
    head = families.get(train_family) or next(iter(families.values()))
    head = head[TRUE_BOX]
    k, n = len(per_seed), head["c"]["episodes"] // len(per_seed)
    out = {"episodes": n, "seeds": [r["seed"] for r in per_seed], "limit_violation": head["limit_violation"]}
    for key in ("c", "m"):
        s = head[key]
        out[key] = s["mean"]
        out[f"{key}_se"] = _binomial_se(s["mean"], n) if k == 1 else s["sd"] / math.sqrt(k)
        out[f"{key}_sd"], out[f"{key}_ci"] = s["sd"], s["ci"]
    out["families"] = families
    return out


def _per_seed_rows(per_seed: list[dict]) -> list[dict]:
    """Each seed's phase summaries (without the curves) and its c%/m% per family and condition."""

    def rates(o: dict) -> dict:
        return {"c": 100 * float(np.mean(o["collided"])), "m": 100 * float(np.mean(o["success"]))}

    return [
        {
            "seed": r["seed"],
            "phases": {
                ph: {k: v for k, v in s.items() if k != "val_history"} for ph, s in r["phases"].items()
            },
            "families": {f: {c: rates(o) for c, o in conds.items()} for f, conds in r["families"].items()},
        }
        for r in per_seed
    ]


def _log(run, setting: AblationSetting, result: dict) -> None:
    run.set_tags({"ablation_group": setting.group, "ablation_variant": setting.variant})
    keys = ("d3_trajectories", "variant", "seeds", "train_family")
    run.log_params({"overrides": setting.params, **{k: result[k] for k in keys}})
    run.log_metrics(
        {f"ablation/{k}": float(result[k]) for k in ("c", "c_se", "m", "m_se", "limit_violation")}
    )
    run.log_metrics(
        {
            f"ablation/{f}/{c}/{key}": float(v[key]["mean"])
            for f, conds in result["families"].items()
            for c, v in conds.items()
            for key in ("c", "m")
        }
    )


def run_ablation(
    setting: AblationSetting,
    base: dict,
    data: SettingData,
    models_dir: Path,
    episodes: int,
    out_dir: Path,
    ctx: StageContext,
) -> dict:
    """Train and evaluate every seed of ``setting``; writes ``out_dir/<name>.json``, logs an MLflow run."""
    p = setting_params(base, setting)
    jobs = [
        SeedJob(
            dataclasses.replace(p, tm=dataclasses.replace(p.tm, seed=seed)),
            setting.variant,
            data.d3,
            setting.d3_limit,
            data.tests,
            Path(models_dir),
            episodes,
            ctx.device,
            setting.contact_model,
        )
        for seed in setting.seeds or (p.tm.seed,)
    ]
    per_seed: list[dict] = [{}] * len(jobs)
    ctx.pool.map(train_seed, jobs, lambda k, r: per_seed.__setitem__(k, r))
    result = {
        "name": setting.name,
        "group": setting.group,
        "variant": setting.variant,
        "overrides": setting.params,
        "contact_model": head_folder(p.variants[setting.variant], setting.contact_model),
        "collision_box": COLLISION_BOX,
        "d3_trajectories": per_seed[0]["d3_trajectories"],
        "train_family": data.train_family,
        **summarise_seeds(per_seed, data.train_family),
        "phases": per_seed[0]["phases"],
        "per_seed": _per_seed_rows(per_seed),
        "variant_config": to_dict(p.variants[setting.variant]),
    }
    write_json(Path(out_dir) / f"{setting.name}.json", result)
    with ctx.run(ABLATION_STAGE, variant=setting.name) as run:
        _log(run, setting, result)
    return result


__all__ = ["SeedJob", "pose_outcomes", "run_ablation", "summarise_seeds", "train_seed", "train_setting"]
