"""``reports/README.md``: one page that a person reads top to bottom, plus ``reports/tables/*``.

:func:`write_report` takes the already-computed result tables (formats in
:mod:`neuroplan.reporting.tables`), the paper's reference tables and free-form ``notes``. Recognised
note keys (all optional; other scalar keys are listed under "Run details"):

* ``profile`` (str), ``params_hash`` (str), ``git_commit`` (str), ``machine`` (str)
* ``counts`` (dict name -> int): dataset / test-set sizes of this run
* ``episodes`` (int): simulator episodes per model × mode × setup (drives the uncertainty caveat)
* ``caveats`` (list[str]): run-specific caveats appended to the generic ones

Nothing here reads params.yaml or the environment; the output depends only on the arguments.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import pandas as pd

from neuroplan.artifacts import write_text
from neuroplan.config import PAPER_FAMILY
from neuroplan.reporting.ablation_merge import merged_experiments
from neuroplan.reporting.ablation_pose import render_ablation_pose
from neuroplan.reporting.ablations import render_ablations
from neuroplan.reporting.fm_signal import render_fm_scale, render_fm_signal
from neuroplan.reporting.obstacle_input import render_family_matrix, render_obstacle_input
from neuroplan.reporting.reference import MODELS, load_reference
from neuroplan.reporting.tables import (
    EXPLOITATION_METRICS,
    Rendered,
    render_geometric,
    render_table1,
    render_table2,
    render_timing,
    write_rendered,
)

README_NAME = "README.md"
TABLES_DIR = "tables"
_PAPER_EPISODES = 200
_RUN_KEYS = ("profile", "params_hash", "git_commit", "machine", "episodes")


def _value(t2: pd.DataFrame, model: str, mode: str, setup: str, metric: str) -> float:
    hit = t2[
        (t2["model"] == model) & (t2["mode"] == mode) & (t2["setup"] == setup) & (t2["metric"] == metric)
    ]
    return float(hit["value"].iloc[0]) if len(hit) else float("nan")


def _claims(t2: pd.DataFrame) -> list[tuple[str, bool | None]]:
    """The paper's main qualitative findings from Table 2, evaluated on ``t2`` (None = not decidable)."""

    def holds(values: list[float], test: Any) -> bool | None:
        return None if any(math.isnan(v) for v in values) else bool(test(values))

    c = [_value(t2, m, "cfg", "obstacle", "c") for m in MODELS]
    m_cfg = [_value(t2, m, "cfg", "obstacle", "m") for m in MODELS]
    m_ik = [_value(t2, m, "ee_ik", "obstacle", "m") for m in MODELS]
    w1 = [_value(t2, "TM1", "cfg", s, "w") for s in ("no_obstacle", "obstacle")]
    w_rect = [_value(t2, m, "cfg", "obstacle", "w") for m in ("TM2", "TM3", "TM4")]
    return [
        ("TM1 collides less than TM2–TM4 (obstacle, Cfg, c%)", holds(c, lambda v: v[0] < min(v[1:4]))),
        ("TM5 (supervised) has the best m% (obstacle, Cfg)", holds(m_cfg, lambda v: v[4] >= max(v))),
        (
            "TM1 follows its waypoints better than TM2–TM4 (obstacle, Cfg, w%)",
            holds([w1[1], *w_rect], lambda v: v[0] > max(v[1:])),
        ),
        ("EE+IK execution is weak for every TM: m% ≤ 57 (obstacle)", holds(m_ik, lambda v: max(v) <= 57.0)),
    ]


def _beyond_claims(t2: pd.DataFrame) -> list[tuple[str, bool | None]]:
    """Our own targets (obstacle, Cfg), beyond the paper; None where a row is missing."""
    models = [m for m in dict.fromkeys(t2["model"]) if m.startswith("TM") and "+" not in m]
    m = {k: _value(t2, k, "cfg", "obstacle", "m") for k in (*models, "interpolation")}
    c = {k: _value(t2, k, "cfg", "obstacle", "c") for k in models}

    def holds(values: list[float], ok: bool) -> bool | None:
        return None if not values or any(math.isnan(v) for v in values) else ok

    tms = [m[k] for k in models]
    return [
        (
            "Every TM reaches at least twice the m% of straight-line interpolation",
            holds([*tms, m["interpolation"]], bool(tms) and min(tms) >= 2 * m["interpolation"]),
        ),
        (
            "TM6 (collision-aware rectification) collides less than TM1",
            holds([c.get("TM6", math.nan), c.get("TM1", math.nan)], c.get("TM6", 0) < c.get("TM1", 0)),
        ),
        ("TM5 reaches c% ≤ 15 and m% ≥ 80", holds([c.get("TM5", math.nan), m.get("TM5", math.nan)],
                                                 c.get("TM5", 99) <= 15 and m.get("TM5", 0) >= 80)),
    ]  # fmt: skip


def _claims_md(ours: pd.DataFrame | None, paper: pd.DataFrame) -> str:
    mark = {True: "yes", False: "**no**", None: "--"}
    ours_claims = _claims(ours) if ours is not None else [(k, None) for k, _ in _claims(paper)]
    lines = ["| Finding (paper, Discussion) | Paper | Ours |", "| :--- | :---: | :---: |"]
    for (text, p), (_, o) in zip(_claims(paper), ours_claims, strict=True):
        lines.append(f"| {text} | {mark[p]} | {mark[o]} |")
    if ours is not None:
        lines += [f"| {text} (beyond the paper) | -- | {mark[o]} |" for text, o in _beyond_claims(ours)]
    return "\n".join(lines) + "\n"


def _run_section(notes: Mapping[str, Any]) -> str:
    lines = ["## What was run", ""]
    for key in _RUN_KEYS:
        if notes.get(key) is not None:
            lines.append(f"- **{key.replace('_', ' ')}**: `{notes[key]}`")
    extra = {k: v for k, v in notes.items() if k not in (*_RUN_KEYS, "counts", "caveats")}
    for key, value in extra.items():
        if isinstance(value, (str, int, float, bool)):
            lines.append(f"- **{key.replace('_', ' ')}**: {value}")
    counts = notes.get("counts") or {}
    if counts:
        lines += ["", "| Quantity | Count |", "| :--- | ---: |"]
        lines += [f"| {k} | {v:,} |" if isinstance(v, int) else f"| {k} | {v} |" for k, v in counts.items()]
    if len(lines) == 2:
        lines.append("_No run details were passed to the report stage._")
    return "\n".join(lines) + "\n"


def _figures_section(figures: list[Path], out_dir: Path) -> str:
    lines = ["## Figures", ""]
    missing = []
    for fig in figures:
        fig = Path(fig)
        if not fig.is_file():
            missing.append(fig)
            continue
        # Relative links keep the page valid wherever the repository is checked out or browsed.
        rel = Path(os.path.relpath(fig.resolve(), out_dir.resolve())).as_posix()
        lines += [f"### {fig.stem.replace('_', ' ')}", "", f"![{fig.stem}]({rel})", ""]
    if not figures:
        lines.append("_No figures were produced in this run._")
    if missing:
        lines.append("Missing (their stage did not run or failed): " + ", ".join(f"`{m}`" for m in missing))
    return "\n".join(lines).rstrip() + "\n"


_HYBRID_CAVEATS = [
    "- **The TM test set is screened by the expert**: it keeps only setups that the RRT-Connect expert "
    "solved and executed cleanly (`neuroplan/data/trajectories.py`), so RRT-Connect's success there is "
    "partly by construction. The *Obstacle (unscreened)* block uses setups drawn from the same "
    "distribution with no planner in the loop (start collision-free, goal reachable by IK), Cfg mode only.",
    "- `<TM>+hybrid` rows: the TM's θ waypoints as the proposal of the verified hybrid planner, as "
    "`neuroplan.Planner` plans it (a proposal that passes the dense check is the plan; one that fails "
    "is repaired or replanned, `neuroplan/planning/hybrid.py`; tiered checker: sphere bounds, PyBullet "
    "for close calls, the scene clearance kept; spheres keep the arm off the table), its plan "
    "time-parameterised to dq_max a step, halved within 5 cm of the clearance "
    "(`neuroplan/planner/pacing.py`), and executed like the other planners "
    "on the same episodes. A query with a failure status (timeout, failed, invalid start/goal) is not "
    "executed and counts as a failure: c%, w%, r, d_goal, s̄, ᾱ, d_exec are over the executed plans, "
    "m_raw% and m% over all episodes (the same holds for RRT-Connect's timeouts). In EE+IK mode the "
    "hybrid's plan is followed through IK of its FK points, which the checker never saw, so only the Cfg "
    "rows carry its collision-free guarantee.",
]


def _caveats(notes: Mapping[str, Any]) -> str:
    episodes = notes.get("episodes")
    lines = [
        "## How to read this page, and caveats",
        "",
        "- Every table cell reads **ours (paper X)**; `--` means not run, not computable "
        "(the paper's IK failures) or not reported. Baseline rows (e.g. RRT-Connect, straight-line "
        "interpolation) have no paper value: the paper did not run them.",
        "- Percentages (c%, m_raw%, m%, w%) are in percent of episodes. m% counts an episode only if the "
        "cube is attached at the end *and* nothing collided, so m% ≤ m_raw%.",
        "- This is a re-implementation, not the authors' code: the scene, robot model, datasets and "
        "controller gains are rebuilt from the paper's description. Expect the same *ordering* of models "
        "where the method transfers, not the same digits.",
    ]
    if isinstance(episodes, int) and episodes > 0:
        se = 100 * math.sqrt(0.25 / episodes)
        lines.append(
            f"- Each simulator cell uses {episodes} episodes (paper: {_PAPER_EPISODES}); a rate's standard "
            f"error is up to ±{se:.1f} points, so differences of a few points between models are noise."
        )
    else:
        lines.append(
            "- Rates from a few hundred episodes carry several points of sampling noise (±3.5 at 200)."
        )
    lines += [
        "- Planning times depend on the machine, the load and the batch size; compare planners only within "
        "this page (one run, one machine).",
        "- Geometric metrics alone can look good for a model that *exploits* rectification: it idles or "
        f"oscillates where the internal models are reliable, then jumps to the goal. Read "
        f"{', '.join(f'`{m}`' for m in EXPLOITATION_METRICS)} and the 3D figures before trusting "
        "low `d_goal` or `d_init`.",
    ]
    lines += _HYBRID_CAVEATS
    lines += [f"- {c}" for c in notes.get("caveats") or []]
    return "\n".join(lines) + "\n"


def _section(title: str, intro: str, rendered: Rendered | None, missing: str, note: str = "") -> str:
    if note:
        intro += f" _{note}_"
    body = rendered.markdown if rendered is not None else f"_{missing}_\n"
    files = f"\nFiles: `tables/{rendered.name}.md`, `.csv`, `.tex`.\n" if rendered is not None else ""
    return f"## {title}\n\n{intro}\n\n{body}{files}"


def write_report(
    out_dir: Path,
    table1: pd.DataFrame | None,
    table2: pd.DataFrame | None,
    timing: pd.DataFrame | None,
    geometric: pd.DataFrame | None,
    figures: list[Path],
    reference_dir: Path,
    notes: dict,
    ablations: pd.DataFrame | None = None,
    fm_signal: dict | None = None,
    fm_scale: list[dict] | None = None,
    obstacle_input: dict[str, dict] | None = None,
    table2_families: dict[str, pd.DataFrame] | None = None,
    family_of: dict[str, str] | None = None,
    ablation_results: list[dict] | None = None,
) -> Path:
    """Write ``out_dir/README.md`` and ``out_dir/tables/*.{md,csv,tex}`` atomically; returns the README.

    Tables 1 and 2 are always rendered (paper values beside ours; ours ``--`` when ``None``); timing
    and geometric tables only when given.
    """
    out_dir = Path(out_dir)
    paper1, paper2 = load_reference(reference_dir)
    r1 = render_table1(table1, paper1)
    r2 = render_table2(table2, paper2)
    rt = render_timing(timing) if timing is not None else None
    rg = render_geometric(geometric) if geometric is not None else None
    ra = render_ablations(ablations) if ablations is not None else None
    rs = render_fm_signal(fm_signal) if fm_signal is not None else None
    rf = render_fm_scale(fm_scale) if fm_scale and len(fm_scale) > 1 else None
    family_of = family_of or {}
    ro = render_obstacle_input(obstacle_input, family_of, PAPER_FAMILY) if obstacle_input else None
    rm = render_family_matrix(obstacle_input, family_of, PAPER_FAMILY) if obstacle_input else None
    r_fam = {f: render_table2(d, None, family=f) for f, d in (table2_families or {}).items()}
    results = ablation_results or []
    rp = render_ablation_pose([*results, *merged_experiments(results)])
    for rendered in (r1, r2, rt, rg, ra, rs, rf, ro, rm, rp, *r_fam.values()):
        if rendered is not None:
            write_rendered(rendered, out_dir / TABLES_DIR)

    profile = notes.get("profile")
    parts = [
        "# neuroplan — results against the paper\n\n"
        "Self-supervised neural trajectory planning with obstacle avoidance on a simulated KUKA iiwa. "
        "This page is generated by the report stage"
        + (f" for profile `{profile}`" if profile else "")
        + "; do not edit it by hand.\n",
        _run_section(notes),
        _section(
            "Table 1 — forward and inverse model test errors",
            "Mean absolute error on the FM/IM test set per transition category (quaternion sub-vectors: "
            "mean geodesic angle in rad).",
            r1,
            "",
            "" if table1 is not None else "Ours: not available in this run (paper values only).",
        ),
        _section(
            "Does the FM stop the arm where the box is?",
            "The self-supervised signal, measured (`diagnose_fm` stage, "
            "`neuroplan/evaluation/fm_signal.py`). Top: the FM's θ error on joints that the box "
            "blocked (realised < half the commanded step) against a model that ignores the box; "
            "*explained* = 1 − FM/naive. Bottom: straight joint-space lines from start to goal on "
            "obstacle setups of the TM test set, executed in Cfg mode; the mean EE distance of the "
            "executed and of the *rectified* waypoints from the line's own, and the collision head's "
            "maximum probability along the line and along the setup's collision-free expert path. A "
            "useful signal rectifies the free lines close to themselves and pushes the colliding ones "
            "off, as the simulator does.",
            rs,
            "Not measured in this run.",
        ),
        _section(
            "The FM signal against FM/IM data scale",
            "The same measurements for FM/IM pairs trained on other D1/D2 sizes (everything else "
            "the default profile): `dvc exp run diagnose_fm -S data.d1_transitions=N -S "
            "data.d2_transitions=N`, its `reports/metrics/fm_signal.json` kept in "
            "`reports/metrics/fm_scale/` (docs/EXPERIMENTS.md). The simulator moves a free line "
            "by about a millimetre; the rectification's offset on free lines is model error.",
            rf,
            "No other data scale measured (reports/metrics/fm_scale/).",
        ),
        _section(
            "Table 2 — simulator evaluation",
            "Executing predicted trajectories in PyBullet: **Cfg.** follows the predicted joint "
            "configurations, **EE+IK** follows inverse kinematics of the predicted end-effector points.",
            r2,
            "",
            "" if table2 is not None else "Ours: not available in this run (paper values only).",
        ),
        "### Paper findings, checked on our numbers\n\n" + _claims_md(table2, paper2),
        *(_family_section(f, r, table2_families[f]) for f, r in r_fam.items()),
        _section(
            "Does a TM use where the box is?",
            "Table 2's obstacle episodes planned again with a counterfactual box in the query while "
            "the simulator keeps the true one (`obstacle_input` stage, "
            "`neuroplan/evaluation/obstacle_input.py`), Cfg mode, ± the standard error. *Another "
            "episode's box*: each query gets the box of the next chosen episode. A planner that "
            "avoids this box collides more with another's than with its own; one whose detour "
            "ignores the box's pose collides as rarely with either, and only *no box* shows that "
            "it reacts to a box at all. On the paper's `midpoint` family every box sits near its "
            "own start-goal midpoint, so start and goal alone already say where a box probably is; "
            "on `anywhere` they do not (scene families: docs/DECISIONS.md). Every TM is tested on "
            "every family's episodes.",
            ro,
            "Not measured in this run.",
        ),
        _section(
            "Train family × test family",
            "The true-box rows above, one column per test family (Cfg mode, obstacle episodes, ± the "
            "standard error): how a TM trained on one box rule does on the other.",
            rm,
            "Not measured in this run.",
        ),
        _section(
            "Ablations — what limits obstacle avoidance",
            "One TM trained from scratch per setting (`ablations.yaml`, `neuroplan ablate`), executed in "
            "Cfg mode on the same fixed obstacle episodes of the TM test set; ± is the standard error "
            "√(p(1−p)/n). The learning curves are under Figures. Rows compare with each other, not "
            "necessarily with Table 2: a setting runs on the TM test set present when it ran, and one "
            "training run per setting does not show the spread between runs (docs/EXPERIMENTS.md).",
            ra,
            "No ablation results in reports/metrics/ablations (run `make ablations`).",
        ),
        _section(
            "Pose use over seeds (ablations)",
            "Ablation settings trained with several seeds (`seeds:` in `ablations.yaml`), each seed "
            "tested on the families in its `test:` list with the true box, another episode's and "
            "none (Cfg mode, obstacle episodes). Cells: mean c% over the seeds ± the SD between "
            "them [the two-level bootstrap 95 % interval over seeds and episodes]. *gap*: another "
            "episode's box minus the true box; a planner that follows the box has a large gap. The "
            "per-seed rates are in `tables/ablation_pose.csv` and the metrics files. A row `A + B` "
            "is one experiment whose seeds were trained in two runs (same settings but the seeds), "
            "summarised over all its seeds.",
            rp,
            "No multi-family ablation results yet (`neuroplan ablate any_tm5 ...`).",
        ),
        _section(
            "Planning time per query",
            "Median, 95th percentile and maximum over the timed queries.",
            rt,
            "Not measured in this run.",
        ),
        _section(
            "Geometric metrics per variant",
            "First evaluation phase on the TM test set (predicted end-effector paths, before any "
            "simulation). "
            "High `oscillation_frac`, `backtrack_frac` or `final_jump` with a large `unused_frac` is the "
            "signature of a model exploiting the rectification signal.",
            rg,
            "Not computed in this run.",
        ),
        _figures_section(list(figures), out_dir),
        _caveats(notes),
    ]
    return write_text(out_dir / README_NAME, "\n".join(parts))


def _family_section(family: str, rendered: Rendered, frame: pd.DataFrame) -> str:
    """Table 2 of one non-paper scene family: its own variants and baselines, no paper column."""
    return _section(
        f"Table 2 on the `{family}` family",
        f"The same evaluation on the `{family}` family's TM test set (scene.obstacle_placement; "
        'docs/DECISIONS.md, "Scene families"): the variants trained on it and the baselines, which '
        "show how often the straight joint line collides there. The paper has no such rows.",
        rendered,
        "",
        "" if len(frame) else "Not evaluated in this run.",
    )


__all__ = ["README_NAME", "TABLES_DIR", "write_report"]
