"""One experiment's seeds written in several ablation files, summarised as one.

A setting's seeds are often trained in two runs (seed 0 first, then seeds 1-2 once it looks worth
it: ``tm6a_hinge_w1`` and ``tm6a_hinge_w1_s12``). Two results are one experiment when everything
that decides a training but the seeds is equal: the variant and its full config, the overrides,
the collision head and the box its term reads, the D3 size and family, and the families and
conditions they were tested on; their seeds must be disjoint.

The merged cell is :func:`neuroplan.evaluation.seeds.seed_summary` of the seeds' 0/1 outcomes,
rebuilt from each seed's rate over its ``n`` episodes (``round(r n / 100)`` ones): the two-level
bootstrap resamples episodes with replacement, so it depends on how many collided, not on which.
"""

from __future__ import annotations

import json

import numpy as np

from neuroplan.evaluation.seeds import seed_summary
from neuroplan.reporting.ablations import collision_box

RATES = ("c", "m")


def _experiment_key(result: dict) -> str:
    """Everything that decides a result but its seeds, as one comparable string."""
    tested = {f: sorted(conds) for f, conds in result["families"].items()}
    keys = ("variant", "variant_config", "overrides", "contact_model", "d3_trajectories", "train_family")
    return json.dumps(
        [{k: result.get(k) for k in keys}, collision_box(result), tested], sort_keys=True, default=str
    )


def _outcomes(cell: dict) -> list[np.ndarray]:
    """(n,) 0/1 arrays, one per seed, with each seed's rate over its ``n`` episodes."""
    n = cell["episodes"] // cell["seeds"]
    return [np.repeat([1.0, 0.0], [k, n - k]) for k in (round(r * n / 100.0) for r in cell["per_seed"])]


def _merge(group: list[dict]) -> dict:
    first = group[0]
    families = {
        f: {
            cond: {
                rate: seed_summary([o for r in group for o in _outcomes(r["families"][f][cond][rate])])
                for rate in RATES
            }
            for cond in conds
        }
        for f, conds in first["families"].items()
    }
    return {
        "name": " + ".join(r["name"] for r in group),
        "train_family": first.get("train_family", ""),
        "seeds": [s for r in group for s in r["seeds"]],
        "families": families,
    }


def merged_experiments(results: list[dict]) -> list[dict]:
    """One merged result (name ``A + B``) per experiment that ``results`` hold in two or more files
    with disjoint seeds, ordered by their first seed; results without ``families`` are left out."""
    groups: dict[str, list[dict]] = {}
    for r in results:
        if r.get("families") and r.get("seeds"):
            groups.setdefault(_experiment_key(r), []).append(r)
    merged = []
    for group in groups.values():
        seeds = [s for r in group for s in r["seeds"]]
        if len(group) > 1 and len(set(seeds)) == len(seeds):
            merged.append(_merge(sorted(group, key=lambda r: min(r["seeds"]))))
    return merged


__all__ = ["merged_experiments"]
