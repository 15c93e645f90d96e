"""``neuroplan.Planner`` speed: verified single queries against RRT-Connect on the same checker, and
batched against single calls (issue 28's targets).

Run: ``.venv/bin/python benchmarks/planner.py --model data/tm/TM1/final [--queries 200] [--profile]``
or ``--quick`` (2 queries; without ``--model`` a random-weight tiny TM, so only the mechanics are
timed). Prints one table, the targets and (``--profile``) where the single calls and the batched
call spend their time (``BATCH_PARTS``: the batched call's share of each part), from a second,
profiled pass: the timed numbers are never measured under cProfile (before 2026-12-25 the single
and batched calls were, and RRT-Connect was not, which cost the planner ~20 % in the ratios).

On fresh obstacle setups (``sample_setup``, seeds no dataset uses), each query is timed, one after
the other so that machine load hits both alike, for

* ``Planner.plan (single)``: one warm ``plan(..., verify=True)`` call per query (FK/IK, the TM, the
  checked plan, the path's FK);
* ``rrt_connect (same checker)``: RRT-Connect + shortcut + time parameterisation on the planner's
  own checker (:func:`neuroplan.planner.checker.sphere_rrt_waypoints`: joint limits, box at the
  clearance with PyBullet's verdicts, table, self contact);

then all queries go through one batched ``Planner.plan`` call: ``batched`` is its time per query.
Targets: single median <= RRT median / 5, single p95 <= RRT median, batched throughput >= 5x singles.
"""

from __future__ import annotations

import argparse
import cProfile
import io
import pstats
import tempfile
import time
from collections import Counter
from pathlib import Path

import numpy as np

from neuroplan import Planner
from neuroplan.config import PlannerConfig, SceneConfig, TMConfig, VariantConfig, load_params
from neuroplan.planner.checker import sphere_rrt_waypoints
from neuroplan.sim import Scene, Setup, sample_setup

SEED = 2828  # setups: SeedSequence([SEED, i]); the datasets use the params' data seed
# --quick (`make bench`): every step runs, in seconds; the numbers mean little
QUICK = {"queries": 2}
# Where a batched verified call spends its time: (label, file suffix, function) of cProfile's
# cumulative entries. The repairs are the queries whose proposal failed, solved one by one; the
# exact tier is PyBullet's distance for a configuration the spheres cannot decide (one call a row,
# whichever query it belongs to), so merging the queries' checks cannot amortise it.
BATCH_PARTS = (
    ("TM forward", "planner/api.py", "_predict"),
    ("batch check of the proposals", "planner/checker.py", "passing_proposals"),
    ("repairs (one by one)", "planner/checker.py", "solve"),
    ("  RRT-Connect (OMPL, in repairs)", "planning/rrt.py", "plan_rrt_connect"),
    ("  shortcuts + final verify", "planning/hybrid.py", "_finish"),
    ("PyBullet exact tier (all)", "sim/scene.py", "clear_of_obstacle"),
    ("sphere bounds (all)", "sim/collision_check.py", "_blocks"),
    ("self contact (all)", "planner/self_check.py", "contact"),
)


def _setups(cfg: SceneConfig, n: int) -> list[Setup]:
    with Scene(cfg) as scene:
        return [sample_setup(scene, np.random.default_rng([SEED, i]), with_obstacle=True) for i in range(n)]


def _random_tm(folder: Path, cfg: SceneConfig) -> Path:
    """A random-weight tiny TM (``--quick`` without ``--model``): times the mechanics only."""
    from neuroplan.models.tm_inference import save_tm
    from neuroplan.training.tm import new_tm

    path = folder / "model.pt"
    save_tm(path, new_tm(TMConfig(n_timesteps=5, d_shared=8), VariantConfig(n_gru=1, d_gru=8)), scene=cfg)
    return path


def _args(setups: list[Setup]) -> tuple:
    return (
        np.stack([s.theta0 for s in setups]),
        np.stack([s.goal_xyz for s in setups]),
        np.stack([s.goal_quat for s in setups]),
        (np.stack([s.obstacle_xyz for s in setups]), np.stack([s.obstacle_quat for s in setups])),
    )


def run(planner: Planner, setups: list[Setup], profile: bool) -> dict:
    """Per-query seconds of single calls and RRT-Connect, the batched call's, statuses, step times."""
    single, rrt, status, steps = [], [], Counter(), []
    prof = cProfile.Profile() if profile else None
    with Scene(planner.scene_cfg) as scene:
        for i, s in enumerate(setups):
            one = [x[i] for x in _args(setups)[:3]]
            box = (s.obstacle_xyz, s.obstacle_quat)
            t = time.perf_counter()
            p = planner.plan(*one, box, theta_goal=s.theta_goal, seed=i)
            single.append(time.perf_counter() - t)
            status[p.status] += 1
            steps.append({**p.times, "status": p.status})
            t = time.perf_counter()
            sphere_rrt_waypoints(planner.hybrid, scene, s, planner.planner_cfg, i)
            rrt.append(time.perf_counter() - t)
    if prof:  # a second pass under the profiler: the timed pass above is not slowed by it
        args = _args(setups)
        prof.enable()
        for i, s in enumerate(setups):
            planner.plan(
                *(x[i] for x in args[:3]), (s.obstacle_xyz, s.obstacle_quat), theta_goal=s.theta_goal, seed=i
            )
        prof.disable()
    per_query, batched = _batched(planner, setups)
    batch_prof = cProfile.Profile() if profile else None
    if batch_prof:  # again under the profiler, after the timed call
        _batched(planner, setups, batch_prof)
    # The same on the queries whose proposal passed as it is: what batching gives when no query
    # needs a repair (repairs run one by one and dominate a batch otherwise).
    passed = [i for i, step in enumerate(steps) if step["status"] == "ok_proposal"]
    clean = _batched(planner, [setups[i] for i in passed])[0] if passed else float("nan")
    statuses = Counter(p.status for p in batched)
    return {"single": np.array(single), "rrt": np.array(rrt), "batched": per_query, "status": status,
            "steps": steps, "batched_status": statuses, "profile": prof,
            "clean": (clean, np.array(single)[passed]), "batch_profile": batch_prof}  # fmt: skip


def _batched(
    planner: Planner, setups: list[Setup], prof: cProfile.Profile | None = None
) -> tuple[float, list]:
    """Seconds per query of one batched verified call on ``setups`` (under ``prof`` if given), and
    its plans."""
    goals = np.stack([s.theta_goal for s in setups])
    if prof:
        prof.enable()
    t = time.perf_counter()
    plans = planner.plan(*_args(setups), theta_goal=goals)
    elapsed = time.perf_counter() - t
    if prof:
        prof.disable()
    return elapsed / len(setups), plans


def batch_parts(prof: cProfile.Profile) -> list[tuple[str, float, float]]:
    """``(label, seconds, share of the whole call)`` of each of ``BATCH_PARTS`` in a profile of one
    batched call (cumulative time; the indented parts lie inside the one above them)."""
    stats = pstats.Stats(prof).stats  # {(file, line, function): (cc, nc, tottime, cumtime, callers)}
    whole = max(v[3] for (f, _, fn), v in stats.items() if f.endswith("planner/api.py") and fn == "plan")
    out = []
    for label, suffix, name in BATCH_PARTS:
        cum = sum(v[3] for (f, _, fn), v in stats.items() if f.endswith(suffix) and fn == name)
        out.append((label, cum, cum / whole if whole else float("nan")))
    return out


def report(out: dict, note: str) -> None:
    """Print the table, the step breakdown and the targets."""
    ms = {k: out[k] * 1e3 for k in ("single", "rrt")}
    print(f"{note}\n\n| planner | median ms | p95 ms | max ms | n |\n|---|---:|---:|---:|---:|")
    names = {"single": "Planner.plan (single, verify)", "rrt": "rrt_connect (same checker)"}
    for key, name in names.items():
        t = ms[key]
        stats = f"{np.median(t):.2f} | {np.percentile(t, 95):.2f} | {t.max():.2f}"
        print(f"| {name} | {stats} | {len(t)} |")
    n = len(ms["single"])
    print(f"| Planner.plan (batched, verify), per query | {out['batched'] * 1e3:.2f} | | | {n} |")
    print(f"\nstatuses (single): {dict(out['status'])}; batched: {dict(out['batched_status'])}")
    keys = ("tm", "check", "repair", "rrt", "smooth", "verify", "total")
    med = {k: 1e3 * float(np.median([s.get(k, 0.0) for s in out["steps"]])) for k in keys}
    print("Planner.plan step medians (ms): " + ", ".join(f"{k} {v:.2f}" for k, v in med.items()))
    by = {st: [1e3 * s["total"] for s in out["steps"] if s["status"] == st] for st in out["status"]}
    print(
        "Planner.plan median by status (ms): "
        + ", ".join(f"{k} {np.median(v):.2f} (n={len(v)})" for k, v in by.items())
    )
    clean, clean_single = out["clean"]
    if len(clean_single):
        gain = clean_single.sum() / (clean * len(clean_single))
        print(
            f"queries whose proposal passed as it is (n={len(clean_single)}): batched {clean * 1e3:.2f} "
            f"ms per query, {gain:.2f}x the throughput of their singles"
        )
    rrt_med = np.median(ms["rrt"])
    speed = ms["single"].sum() / (out["batched"] * 1e3 * len(ms["single"]))
    print(
        f"\ntargets: single median {np.median(ms['single']):.2f} <= {rrt_med / 5:.2f} (RRT median / 5): "
        f"{np.median(ms['single']) <= rrt_med / 5}; single p95 {np.percentile(ms['single'], 95):.2f} <= "
        f"{rrt_med:.2f}: {np.percentile(ms['single'], 95) <= rrt_med}; batched throughput {speed:.2f}x "
        f"the single calls (>= 5): {speed >= 5}"
    )
    if out["profile"] is not None:
        buf = io.StringIO()
        pstats.Stats(out["profile"], stream=buf).sort_stats("cumulative").print_stats(25)
        print("\nprofile of the single calls (cProfile, cumulative):\n" + buf.getvalue())
    if out.get("batch_profile") is not None:
        print("\nthe batched call under cProfile:\n\n| part | s | share |\n|---|---:|---:|")
        for label, seconds, share in batch_parts(out["batch_profile"]):
            print(f"| {label} | {seconds:.3f} | {100 * share:.1f} % |")


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--model", type=Path, default=None, help="TM folder or model.pt")
    parser.add_argument(
        "--params",
        type=Path,
        default=None,
        help="params.yaml: planner, budget; scene if the checkpoint has none",
    )
    parser.add_argument("--queries", type=int, default=200)
    parser.add_argument("--quick", action="store_true", help="2 queries; a random tiny TM without --model")
    parser.add_argument("--profile", action="store_true", help="cProfile the single and the batched calls")
    parser.add_argument("--torch-threads", type=int, default=1, help="torch intra-op threads (1: latency)")
    args = parser.parse_args()
    if args.quick:  # flags given explicitly still win
        parser.set_defaults(**QUICK)
        args = parser.parse_args()
    import torch

    torch.set_num_threads(args.torch_threads)
    n = args.queries
    params = load_params(args.params) if args.params else None
    scene = params.scene if params else None
    planner_cfg, budget = (params.planner, params.eval.hybrid_budget) if params else (PlannerConfig(), 1.0)
    with tempfile.TemporaryDirectory() as tmp:
        model = args.model or _random_tm(Path(tmp), scene or SceneConfig())
        note = f"model {model}" + ("" if args.model else " (random weights: mechanics only)")
        with Planner.load(model, scene=scene, planner=planner_cfg, budget=budget) as planner:
            out = run(planner, _setups(planner.scene_cfg, n), args.profile)
    report(out, f"{note}; {n} obstacle queries; torch threads {args.torch_threads}")


if __name__ == "__main__":
    main()
