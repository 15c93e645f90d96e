"""End-to-end: a real ``dvc repro`` of the tiny profile in a throw-away copy of the project.

The session fixture ``tiny_project`` (tests/integration/conftest.py) runs the first full repro; its
follow-ups (``pipeline_followups``, on a clone of that project, beside the fault tests) add the two
more the checks need -- a second run that must be a no-op, and a run after adding a TM7 variant in
variants.yaml only -- and the tests read what they left behind in the clone.
"""

from __future__ import annotations

import json
import math
import re

import pandas as pd
import pytest
import yaml
from dvc_project import BIN, Followups, Repro, stage_name

from neuroplan.config import TM_PHASES, load_params
from neuroplan.pipeline.dvc_deps import pipeline_files
from neuroplan.pipeline.tm_stages import passes_through

# TM6: collision-aware rectification; TM5A: TM5's regime on the "anywhere" family (profiles/tiny.yaml).
# The test project drops the others (dvc_project.DROPPED): Table 2 shows their paper rows without ours.
VARIANTS = ("TM3", "TM4", "TM6", "TM5A")
NOT_TRAINED = ("TM1", "TM2", "TM5")
FAMILIES = ("midpoint", "anywhere")
ANYWHERE = {"scene": {"obstacle_placement": "anywhere"}}
PAPER_VARIANTS = tuple(v for v in VARIANTS if v != "TM5A")  # Table 2 of the paper's family
DATA_STAGES = (
    "transitions",
    *(f"trajectories@{f}" for f in FAMILIES),
    "train_fm",
    "train_im",
    "evaluate_fm_im",
    "train_contact",
    "train_distance",
    "diagnose_fm",
    *(f"evaluate_baselines@{f}" for f in FAMILIES),
)

pytestmark = pytest.mark.slow


def _fail(what: str, r: Repro) -> None:
    pytest.fail(f"{what} failed (exit {r.returncode}) after {r.seconds:.0f} s:\n{r.output[-6000:]}")


@pytest.fixture(scope="module")
def project(pipeline_followups: Followups) -> Followups:
    p = pipeline_followups
    print(
        f"\ndvc repro timings: first {p.first.seconds:.0f} s, second {p.second.seconds:.0f} s, "
        f"TM7 {p.tm7.seconds:.0f} s"
    )
    return p


# ---------------------------------------------------------------- first repro


def test_first_repro_runs_every_stage(project: Followups) -> None:
    ran = set(project.first.ran)
    expected = {
        *DATA_STAGES,
        "timing",
        "report",
        *(f"unscreened@{f}" for f in FAMILIES),
        "evaluate_unscreened",
        *(
            f"{s}@{v}"
            for s in ("tm_supervised", "tm_priors", "tm_rectify", "evaluate_tm", "obstacle_input")
            for v in VARIANTS
        ),
    }
    assert expected <= ran, sorted(expected - ran)
    assert "Traceback" not in project.first.output


def test_every_stage_output_exists(project: Followups) -> None:
    d = project.dir
    expected = [
        *(f"data/transitions/{n}/meta.json" for n in ("d1", "d2", "test")),
        *(f"data/{n}/{f}/meta.json" for n in ("d3", "tm_test", "unscreened") for f in FAMILIES),
        "data/models/fm/model.pt",
        "data/models/im/model.pt",
        "data/models/contact/model.pt",
        "data/models/distance/model.pt",
        *(f"data/tm/{v}/{phase}/model.pt" for v in VARIANTS for phase in ("supervised", "priors", "final")),
        *(f"reports/metrics/eval/{v}.json" for v in VARIANTS),
        *(f"reports/metrics/obstacle_input/{v}.json" for v in VARIANTS),
        *(f"reports/figures/trajectories_{v}.png" for v in VARIANTS),
        *(f"reports/metrics/eval/baselines/{f}.json" for f in FAMILIES),
        *(f"reports/metrics/trajectories/{f}.json" for f in FAMILIES),
        "reports/metrics/eval/unscreened.json",
        "data/eval/unscreened/episodes.parquet",
        "reports/metrics/transitions.json",
        "reports/metrics/fm.json",
        "reports/metrics/im.json",
        "reports/metrics/fm_im.json",
        "reports/metrics/fm_signal.json",
        "reports/metrics/timing.csv",
        "reports/plots/fm_history.csv",
        "reports/plots/im_history.csv",
        "reports/fm_im/table.md",
        "reports/fm_im/table.csv",
        "reports/fm_im/table.tex",
        "reports/README.md",
        "reports/tables/table1_fm_im.md",
        "reports/tables/table2_sim.md",
        "reports/tables/fm_signal.md",
        "reports/tables/obstacle_input.md",
        *(f.relative_to(d).with_name("dvc.lock").as_posix() for f in pipeline_files(d)),  # one per file
    ]
    missing = [p for p in expected if not (d / p).is_file()]
    assert not missing, missing
    meta = json.loads((d / "data/transitions/d1/meta.json").read_text())
    assert meta["counts"]["transitions"] == 400  # profiles/tiny.yaml
    assert list((d / "data/transitions/d1").glob("part-*.parquet"))


def test_metrics_files_hold_numbers(project: Followups) -> None:
    d = project.dir / "reports/metrics"
    signal = json.loads((d / "fm_signal.json").read_text())
    lines = signal["lines"]
    assert lines["colliding_lines"]["n"] + lines["free_lines"]["n"] == 2  # eval.episodes (tiny)
    assert signal["blocked_joints"]["blocked"]["n"] > 0
    assert signal["data"] == {"fm": {"samples": 400}, "im": {"samples": 400}}  # tiny D1 / D2
    # The pipeline's contact head is diagnosed beside the FM's: its scores, its calibration, and the
    # candidate rectifications that need it.
    assert {"fm", "contact"} <= set(signal["calibration"])
    measured = [row for row in lines.values() if row["n"]]
    assert measured and all({"p_line__contact", "dev_rectified__contact_kin"} <= set(r) for r in measured)
    contact = json.loads((d / "contact.json").read_text())
    assert contact["n_train"] > 0 and 0 < contact["contact_rate"] < 1
    distance = json.loads((d / "distance.json").read_text())
    assert distance["cost"] == "hinge" and distance["n_train"] > 0 and 0 <= distance["val_mae_m"] < 0.15
    # TM6 weighs the distance head (collision_head: distance): its rectification logs the term.
    history = pd.read_csv(project.dir / "reports/plots/tm/TM6_rectify.csv")
    assert "tm_rectify_l_col" in history and history["tm_rectify_l_col"].dropna().ge(0).all()
    tm6 = json.loads((d / "eval/TM6.json").read_text())
    assert set(tm6["sim"]) == {"cfg", "ee_ik"} or len(tm6["sim"]) == 2
    for per_setup in tm6["sim"].values():
        assert set(per_setup) == {"no_obstacle", "obstacle"}
        for vals in per_setup.values():
            assert 0 <= vals["c"] <= 100 and 0 <= vals["m"] <= 100
    assert tm6["geometric"]
    assert set(tm6["hybrid"]["sim"]["cfg"]) == {"no_obstacle", "obstacle"}
    counterfactual = json.loads((d / "obstacle_input/TM6.json").read_text())
    assert set(counterfactual) == set(FAMILIES)  # every TM is tested on every family
    assert all(set(c) == {"true", "swapped", "none"} for c in counterfactual.values())
    # The true box of its own family gives Table 2's obstacle Cfg episodes exactly (same plans, same
    # simulator), for a midpoint-trained and an anywhere-trained TM alike.
    assert counterfactual["midpoint"]["true"] == tm6["sim"]["cfg"]["obstacle"]
    tm5a = json.loads((d / "eval/TM5A.json").read_text())
    assert (
        json.loads((d / "obstacle_input/TM5A.json").read_text())["anywhere"]["true"]
        == tm5a["sim"]["cfg"]["obstacle"]
    )
    for family in FAMILIES:
        baselines = json.loads((d / f"eval/baselines/{family}.json").read_text())
        assert set(baselines) == {"rrt_connect", "interpolation"}
    unscreened = json.loads((d / "eval/unscreened.json").read_text())
    planners = {*VARIANTS, *(f"{v}+hybrid" for v in VARIANTS), "rrt_connect", "interpolation"}
    assert planners <= set(unscreened)  # every trained variant; a TM7 trained by another test may join
    assert all(set(m["sim"]) == {"cfg"} for m in unscreened.values())
    timing = (project.dir / "reports/metrics/timing.csv").read_text()
    assert "rrt_connect (spheres)" in timing and all(f"{v}+hybrid" in timing for v in VARIANTS)


def _table_rows(md: str) -> list[list[str]]:
    """Body rows of every Markdown table in ``md`` (header and alignment rows left out)."""
    rows = [
        [c.strip() for c in line.strip().strip("|").split("|")]
        for line in md.splitlines()
        if line.startswith("|")
    ]
    return [r for r in rows if not all(set(c) <= set(":- ") for c in r)]


def _sections(md: str) -> dict[str, list[list[str]]]:
    """Table rows under each bold ``**Setup**`` heading."""
    parts = re.split(r"^\*\*(.+?)\*\*\s*$", md, flags=re.M)
    return {parts[i].strip().lower(): _table_rows(parts[i + 1]) for i in range(1, len(parts) - 1, 2)}


def test_table2_has_every_paper_row(project: Followups) -> None:
    sections = _sections((project.dir / "reports/tables/table2_sim.md").read_text())
    assert set(sections) == {"no obstacle", "obstacle", "obstacle (unscreened)"}, list(sections)
    unscreened = {(r[0], r[1].lower().rstrip(".")) for r in sections.pop("obstacle (unscreened)")[1:]}
    assert {(f"{v}+hybrid", "cfg") for v in VARIANTS} | {("rrt_connect", "cfg"), ("TM6", "cfg")} <= unscreened
    for setup, rows in sections.items():
        cells = {(r[0], r[1].lower().rstrip(".")): r[2:] for r in rows[1:]}  # rows[0] is the header
        assert all((f"{v}+hybrid", mode) in cells for v in PAPER_VARIANTS for mode in ("cfg", "ee+ik"))
        for model in (*PAPER_VARIANTS, "rrt_connect", "interpolation"):
            for mode in ("cfg", "ee+ik"):
                assert (model, mode) in cells, (setup, model, mode, sorted(cells))
                values = cells[(model, mode)]
                assert len(values) == len(rows[0]) - 2
                assert all(re.match(r"-?\d", v) for v in values), (setup, model, mode, values)
        # our value beside the paper's for the paper's own rows; a paper variant this run did not
        # train keeps the paper's row, with a dash for ours
        assert "(paper " in " ".join(cells[("TM4", "cfg")])
        for model in NOT_TRAINED:
            assert all(v.startswith("-- (paper ") for v in cells[(model, "cfg")]), cells[(model, "cfg")]
    # The anywhere family's Table 2: its own variant and its baselines, no paper column.
    other = (project.dir / "reports/tables/table2_anywhere.md").read_text()
    assert (
        "| TM5A |" in other
        and "| rrt_connect |" in other
        and "(paper " not in other
        and "| TM6 |" not in other
    )


def test_table1_has_three_categories(project: Followups) -> None:
    rows = _table_rows((project.dir / "reports/tables/table1_fm_im.md").read_text())
    header, body = rows[0], rows[1:]
    assert [r[0].lower() for r in body] == ["no obstacle", "colliding", "non-colliding"]
    assert any("θ" in h or "theta" in h.lower() for h in header) and any(h.startswith("IM") for h in header)
    assert all("(paper " in r[1] for r in body)
    assert _table_rows((project.dir / "reports/fm_im/table.md").read_text())


def test_report_readme_contains_both_tables(project: Followups) -> None:
    readme = (project.dir / "reports/README.md").read_text()
    t1 = (project.dir / "reports/tables/table1_fm_im.md").read_text()
    t2 = (project.dir / "reports/tables/table2_sim.md").read_text()
    for table in (t1, t2):
        body = [line for line in table.splitlines() if line.startswith("|")]
        assert body and all(line in readme for line in body[:3] + body[-2:])
    for v in VARIANTS:
        assert v in readme
    assert "## Does a TM use where the box is?" in readme
    counterfactual = (project.dir / "reports/tables/obstacle_input.md").read_text()
    rows = [line for line in counterfactual.splitlines() if line.startswith("| TM")]
    assert len(rows) >= len(VARIANTS) and all(line in readme for line in rows)


def test_dvc_metrics_show(project: Followups) -> None:
    out = project.run(str(BIN / "dvc"), "metrics", "show")
    assert out.returncode == 0, out.stderr
    for name in ("reports/metrics/fm.json", "reports/metrics/eval/TM6.json"):
        assert name in out.stdout, out.stdout[:2000]


def test_mlflow_runs_are_tagged(project: Followups) -> None:
    from mlflow.tracking import MlflowClient

    client = MlflowClient(tracking_uri=project.tracking_uri)
    exp = client.get_experiment_by_name("neuroplan")
    assert exp is not None
    runs = client.search_runs([exp.experiment_id], max_results=1000)
    assert runs
    for run in runs:
        assert {"stage", "params_hash"} <= set(run.data.tags), run.data.tags
    stages = {r.data.tags["stage"] for r in runs}
    assert {"transitions", "trajectories", "train_fm", "train_im", "train_tm", "evaluate_fm_im"} <= stages
    assert all(r.info.status == "FINISHED" for r in runs), {r.info.run_name: r.info.status for r in runs}
    tm_runs = [r for r in runs if r.data.tags["stage"] == "train_tm"]
    assert all(r.data.tags.get("variant") for r in tm_runs)
    for v in (*VARIANTS, "TM7"):
        details = [r for r in runs if r.info.run_name == f"{v} · evaluate_tm"]
        assert len(details) == 1, f"{v}: {len(details)} evaluate_tm runs"
        assert any(k.startswith("sim/") for k in details[0].data.metrics)
        assert any(k.startswith("geo/") for k in details[0].data.metrics)


def test_mlflow_compares_the_variants_like_the_report(project: Followups) -> None:
    """One run per variant carries its Table 2 numbers (short names, docs/TRACKING.md) and its timing,
    found through the tracking store's query API exactly as a user would; the phases are its children."""
    import mlflow
    import pandas as pd

    from neuroplan.artifacts import file_sha256

    before = mlflow.get_tracking_uri()
    mlflow.set_tracking_uri(project.tracking_uri)
    try:
        exp = mlflow.get_experiment_by_name("neuroplan")
        assert exp.tags["mlflow.experimentKind"] == "custom_model_development"  # not the GenAI view
        runs = mlflow.search_runs(experiment_names=["neuroplan"], filter_string="tags.run_kind = 'variant'")
        children = mlflow.search_runs(experiment_names=["neuroplan"], filter_string="tags.run_kind = 'phase'")
    finally:
        mlflow.set_tracking_uri(before)
    timing = pd.read_csv(project.dir / "reports/metrics/timing.csv")
    params = load_params(project.dir / "params.yaml")
    for v in (*VARIANTS, "TM7"):
        mine = runs[runs["tags.variant"] == v]
        assert list(mine["tags.mlflow.runName"]) == [v], (
            f"{v}: variant runs {list(mine['tags.mlflow.runName'])}"
        )
        run = mine.iloc[0]
        assert run["tags.model_sha256"] == file_sha256(project.dir / f"data/tm/{v}/final/model.pt")
        report = json.loads((project.dir / f"reports/metrics/eval/{v}.json").read_text())
        for block, prefix in ((report["sim"], ""), (report["hybrid"]["sim"], "hyb_")):
            for mode, short_mode in (("cfg", "cfg"), ("ee_ik", "ik")):
                for setup, short_setup in (("no_obstacle", "free"), ("obstacle", "obs")):
                    for metric in ("c", "m"):
                        key = f"metrics.{prefix}{metric}_{short_mode}_{short_setup}"
                        want = block[mode][setup][metric]  # NaN (not logged) if nothing was planned
                        assert run.get(key, math.nan) == pytest.approx(want, nan_ok=True), (v, key)
        single = timing[(timing.planner == v) & (timing.kind == "single")].median_ms.iloc[0]
        assert run["metrics.ms_tm"] == pytest.approx(single, rel=1e-3)  # the CSV keeps 4 digits
        phases = children[children["tags.mlflow.parentRunId"] == run["run_id"]]
        # A phase with no epochs after another copies its checkpoint and has no run of its own.
        variant = params.variants[v]
        trained = [p for p in TM_PHASES if not passes_through(variant, p, has_init=p != "supervised")]
        if v == "TM5A":  # supervised only on the tiny profile: its priors and rectify copy that model
            assert trained == ["supervised"]
        assert sorted(phases["tags.mlflow.runName"]) == sorted(f"{v} · {p}" for p in trained), v


# ---------------------------------------------------------------- second repro: nothing to do


def test_second_repro_is_a_no_op(project: Followups) -> None:
    r = project.second
    assert r is not None
    if r.returncode != 0:
        _fail("second dvc repro", r)
    assert r.ran == [], f"second repro re-ran {r.ran}"
    unchanged = {stage_name(n) for n in re.findall(r"Stage '([^']+)' didn't change", r.output)}
    assert unchanged == set(project.first.ran), sorted(unchanged ^ set(project.first.ran))
    assert "up to date" in project.status_after_second.lower(), project.status_after_second


# ---------------------------------------------------------------- a TM7 variant added in variants.yaml only


def test_new_variant_trains_without_rerunning_data(project: Followups) -> None:
    r = project.tm7
    assert r is not None
    if r.returncode != 0:
        _fail("dvc repro after adding TM7", r)
    ran = set(r.ran)
    assert {"tm_rectify@TM7", "evaluate_tm@TM7"} <= ran, sorted(ran)
    assert not ran & set(DATA_STAGES), sorted(ran & set(DATA_STAGES))
    assert not {x for x in ran if re.search(r"@TM[1-6]$", x)}, sorted(ran)
    d = project.dir
    assert (d / "data/tm/TM7/final/model.pt").is_file()
    assert (d / "reports/metrics/eval/TM7.json").is_file()
    assert "TM7" in (d / "reports/README.md").read_text()


# ---------------------------------------------------------------- ablations on the tiny project


def test_ablations_train_evaluate_and_reach_the_report(project: Followups) -> None:
    settings = {
        "episodes": 2,
        "settings": {
            # a params override and a D3 limit in one setting (each training costs a fifth of the test)
            "tm6_small": {
                "variant": "TM6",
                "params": {"variants": {"TM6": {"w_col": 2.0}}},
                "d3_limit": 8,
                "group": "scale",
            },
            # Two seeds as parallel work items on the pipeline's "anywhere" data, both families tested;
            # the second seed alone runs in this process: the same numbers, bit for bit.
            "any_seeds": {"variant": "TM5A", "params": ANYWHERE, "seeds": [0, 1], "test": list(FAMILIES)},
            "any_seed1": {"variant": "TM5A", "params": ANYWHERE, "seeds": [1], "test": list(FAMILIES)},
        },
    }
    path = project.dir / "abl.yaml"
    path.write_text(yaml.safe_dump(settings))
    r = project.run(str(BIN / "neuroplan"), "ablate", "--settings", str(path))
    assert r.returncode == 0, r.stderr[-3000:]
    out = project.dir / "reports/metrics/ablations"
    res = json.loads((out / "tm6_small.json").read_text())
    assert res["episodes"] == 2 and 0 <= res["c"] <= 100 and 0 <= res["m"] <= 100
    assert res["limit_violation"] == 0.0  # the theta head is bounded
    assert res["d3_trajectories"] == 8 and res["variant_config"]["w_col"] == 2.0
    seeds, one = (json.loads((out / f"{n}.json").read_text()) for n in ("any_seeds", "any_seed1"))
    assert seeds["seeds"] == [0, 1] and seeds["train_family"] == "anywhere"
    assert set(seeds["families"]) == set(FAMILIES)
    assert all(set(c) == {"true", "swapped", "none"} for c in seeds["families"].values())
    assert seeds["families"]["anywhere"]["true"]["c"]["per_seed"] == [
        r["families"]["anywhere"]["true"]["c"] for r in seeds["per_seed"]
    ]
    assert seeds["per_seed"][1] == one["per_seed"][0]  # executor worker == in-process, to the bit
    # where each phase ended (0: keep_best returned its starting weights), so a kept start is visible
    for r in seeds["per_seed"]:
        assert all(0 <= ph["best_epoch"] <= ph["epochs"] for ph in r["phases"].values()), r["phases"]
    assert not (project.dir / "data/ablations").exists() or not any(
        (project.dir / "data/ablations").iterdir()
    )
    rep = project.run(str(BIN / "dvc"), "repro", "report")
    assert rep.returncode == 0, (rep.stdout + rep.stderr)[-3000:]
    readme = (project.dir / "reports/README.md").read_text()
    assert "Ablations" in readme and "tm6_small" in readme
