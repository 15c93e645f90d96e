"""Report stage: gathers the stage metrics into Tables 1-2, timing and geometric tables and writes
``reports/README.md`` (a page to read top to bottom)."""

from __future__ import annotations

import json
from collections.abc import Iterable
from pathlib import Path

import pandas as pd

from neuroplan.errors import ArtifactError

UNSCREENED_EVAL = "unscreened.json"  # every planner on the unscreened set (eval/), not a variant
VARIANT_FIGURE = "trajectories_{}.png"  # evaluate_tm@V's figure (pipelines/evaluate_tm/dvc.yaml)


def _load_json(path: Path) -> dict:
    try:
        return json.loads(Path(path).read_text())
    except FileNotFoundError:
        raise ArtifactError(f"{path}: missing; run the stage that writes it (dvc repro)") from None
    except json.JSONDecodeError as exc:
        raise ArtifactError(f"{path}: corrupt JSON ({exc.msg}); rerun its stage") from None


def _variant_evals(eval_dir: Path, variants: Iterable[str]) -> list[Path]:
    """``eval/<variant>.json`` of the variants in params, in their order: never the files on disk
    (DVC deletes no removed ``foreach`` item's outputs, so a dropped variant's file stays)."""
    return [Path(eval_dir) / f"{v}.json" for v in variants]


def table2_frame(eval_dir: Path, family_of: dict[str, str], paper_family: str) -> pd.DataFrame:
    """Long frame (family, model, mode, setup, metric, value) from the TMs' ``eval/<name>.json``
    (the variants of ``family_of``, each on its training family), the baselines'
    ``eval/baselines/<family>.json`` and ``eval/unscreened.json`` (every planner, on the paper's family)."""
    rows = []
    # Row order as Table 2 has always listed them: the TMs, the baselines, the unscreened set.
    files = [(p, family_of[p.stem]) for p in _variant_evals(eval_dir, family_of)]
    files += [(p, p.stem) for p in sorted((Path(eval_dir) / "baselines").glob("*.json"))]
    unscreened = Path(eval_dir) / UNSCREENED_EVAL
    files += [(unscreened, paper_family)] if unscreened.is_file() else []
    for path, family in files:
        data = _load_json(path)
        models = {path.stem: data} if "sim" in data else data  # baselines hold several planners
        for key in [k for k in models if "hybrid" in models[k]]:  # a TM's "<name>+hybrid" row
            models[f"{key}+hybrid"] = models[key]["hybrid"]
        for model, m in models.items():
            for mode, per_setup in m["sim"].items():
                for setup, vals in per_setup.items():
                    rows += [
                        {
                            "family": family,
                            "model": model,
                            "mode": mode,
                            "setup": setup,
                            "metric": k,
                            "value": v,
                        }
                        for k, v in vals.items()
                        if k != "episodes"
                    ]
    return pd.DataFrame(rows, columns=["family", "model", "mode", "setup", "metric", "value"])


def geometric_frame(eval_dir: Path, variants: Iterable[str]) -> pd.DataFrame:
    """Long frame (variant, setup, metric, value) of the TM geometric metrics of ``variants``."""
    rows = []
    for path in _variant_evals(eval_dir, variants):
        data = _load_json(path)
        for key, value in data.get("geometric", {}).items():
            setup, metric = key.split("/", 1)
            if metric != "n":
                rows.append({"variant": path.stem, "setup": setup, "metric": metric, "value": value})
    return pd.DataFrame(rows, columns=["variant", "setup", "metric", "value"])


def table1_frame(fm_im_json: Path) -> pd.DataFrame:
    data = _load_json(fm_im_json)
    data.pop("counts", None)
    return pd.DataFrame.from_dict(data, orient="index")


def ablation_results(ablation_dir: Path) -> list[dict]:
    """Every ``ablations/<name>.json`` as written (sorted by name)."""
    return [_load_json(p) for p in sorted(Path(ablation_dir).glob("*.json"))]


def ablation_frame(ablation_dir: Path) -> pd.DataFrame | None:
    """One row per ablation setting from ``ablations/<name>.json`` (None when there is none)."""
    from neuroplan.reporting.ablations import COLLISION_BOX, collision_box, flatten_overrides

    rows = []
    for path in sorted(Path(ablation_dir).glob("*.json")):
        d = _load_json(path)
        head = d.get("contact_model", "contact")  # the collision head's folder, when not the default
        shown = {**d["overrides"], **({"contact_model": head} if head != "contact" else {})}
        shown |= {"collision_box": box} if (box := collision_box(d)) not in (None, COLLISION_BOX) else {}
        rows.append(
            {**{k: v for k, v in d.items() if not isinstance(v, dict)}, "overrides": flatten_overrides(shown)}
        )
    return pd.DataFrame(rows) if rows else None


def report_stage(
    metrics_dir: Path,
    reference_dir: Path,
    figures_dir: Path,
    out_dir: Path,
    notes: dict,
    family_of: dict[str, str],
    paper_family: str,
) -> Path:
    """Write the report; ``notes`` carries the run description (profile, counts, machine);
    ``family_of``: each variant in params (the report's variants: never the folders on disk) and its
    training family; the paper's own Table 2 is ``paper_family``'s."""
    from neuroplan.reporting.report import write_report

    metrics_dir = Path(metrics_dir)
    timing_csv = metrics_dir / "timing.csv"
    timing = pd.read_csv(timing_csv) if timing_csv.is_file() else None
    data_counts = {}
    sources = [("", metrics_dir / "transitions.json")]
    sources += [(f"{p.stem} ", p) for p in sorted((metrics_dir / "trajectories").glob("*.json"))]
    for prefix, path in sources:
        if path.is_file():
            data_counts.update(
                {prefix + k: v.get("transitions", v.get("trajectories")) for k, v in _load_json(path).items()}
            )
    ablations = ablation_frame(metrics_dir / "ablations")
    if ablations is not None:
        from neuroplan.reporting.ablations import plot_learning_curves

        plot_learning_curves(ablations, Path(figures_dir) / "learning_curves.png")
    # A figure left by a removed variant stays on disk (DVC deletes no dropped foreach output).
    ours = {VARIANT_FIGURE.format(v) for v in family_of}
    figures = [
        f
        for f in sorted(Path(figures_dir).glob("*.png"))
        if f.name in ours or not f.match(VARIANT_FIGURE.format("*"))
    ]
    notes = {**notes, "counts": data_counts}
    signal_json = metrics_dir / "fm_signal.json"
    signal = _load_json(signal_json) if signal_json.is_file() else None
    # Other data scales (experiments); the pipeline's own run is one point of the curve.
    scale = {}
    for path in sorted((metrics_dir / "fm_scale").glob("*.json")):
        run = _load_json(path)
        scale[run["data"]["fm"]["samples"]] = run
    if signal is not None and "data" in signal:
        scale[signal["data"]["fm"]["samples"]] = signal
    inputs = [metrics_dir / "obstacle_input" / f"{v}.json" for v in family_of]
    obstacle_input = {p.stem: _load_json(p) for p in inputs if p.is_file()}
    table2 = table2_frame(metrics_dir / "eval", family_of, paper_family)
    others = {
        f: d.drop(columns="family") for f, d in table2.groupby("family", sort=True) if f != paper_family
    }
    return write_report(
        out_dir,
        table1_frame(metrics_dir / "fm_im.json"),
        table2[table2["family"] == paper_family].drop(columns="family"),
        timing,
        geometric_frame(metrics_dir / "eval", family_of),
        figures,
        reference_dir,
        notes,
        ablations,
        signal,
        list(scale.values()),
        obstacle_input or None,
        others,
        family_of,
        ablation_results(metrics_dir / "ablations"),
    )
