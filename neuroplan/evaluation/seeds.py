"""A rate over several trainings: its mean over seeds, the spread between seeds, and a bootstrap interval.

One training is one draw: two seeds of the same setting can differ by more than the episodes' own
noise (TM2's four trainings spread 12 points). So a rate that a target names is summarised over
``k`` trainings, each evaluated on the same ``n_i`` episodes:

- ``mean`` = (1/k) Σ_i r_i with r_i = 100 · (1/n_i) Σ_j x_ij, x_ij ∈ {0, 1};
- ``sd`` = the sample standard deviation of the r_i (ddof 1; 0 for one seed);
- ``ci`` = the 2.5 / 97.5 % percentiles of the two-level bootstrap: draw k seeds with replacement,
  then, within each drawn seed, its n_i episodes with replacement, and take the mean rate. It holds
  both sources of noise (which training, which episodes); with one seed it is the episodes' own
  bootstrap interval.

The bootstrap draws come from a fixed seed, so the same outcomes give the same interval.
"""

from __future__ import annotations

import numpy as np

BOOTSTRAP_SAMPLES = 2000
BOOTSTRAP_SEED = 20261218
CI_LEVEL = 0.95


def _bootstrap_means(x: list[np.ndarray], samples: int) -> np.ndarray:
    """(samples,) two-level bootstrap means of the 0/1 outcomes ``x`` (k arrays): per sample, k seeds
    drawn with replacement, each drawn seed's episodes resampled on their own. Vectorised per seed:
    all draws of seed i at once, (m_i, n_i) episode indices for its m_i drawn places."""
    rng = np.random.default_rng(np.random.SeedSequence(BOOTSTRAP_SEED))
    k = len(x)
    drawn = rng.integers(k, size=(samples, k))  # (B, k) seed of each drawn place
    means = np.empty((samples, k))
    for i, xi in enumerate(x):
        where = drawn == i
        picks = rng.integers(len(xi), size=(int(where.sum()), len(xi)))  # (m_i, n_i)
        means[where] = xi[picks].mean(axis=1)
    return means.mean(axis=1)


def seed_summary(outcomes: list[np.ndarray], samples: int = BOOTSTRAP_SAMPLES) -> dict:
    """``{mean, sd, ci: [lo, hi], per_seed: [r_i], seeds: k, episodes: Σ n_i}`` (percentages) of the
    per-seed 0/1 ``outcomes`` (k arrays, (n_i,) each, e.g. "collided" per episode)."""
    if not outcomes or any(len(o) == 0 for o in outcomes):
        raise ValueError("seed_summary needs at least one seed, each with at least one episode")
    x = [np.asarray(o, dtype=np.float64) for o in outcomes]
    rates = np.array([100.0 * o.mean() for o in x])
    boot = _bootstrap_means(x, samples)
    tail = (1.0 - CI_LEVEL) / 2.0
    lo, hi = np.quantile(100.0 * boot, [tail, 1.0 - tail])
    return {
        "mean": float(rates.mean()),
        "sd": float(rates.std(ddof=1)) if len(x) > 1 else 0.0,
        "ci": [float(lo), float(hi)],
        "per_seed": [float(r) for r in rates],
        "seeds": len(x),
        "episodes": int(sum(len(o) for o in x)),
    }
