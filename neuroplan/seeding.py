"""Seed derivation: one base seed per params section, every other seed derived from it.

``derive_seed(base, "tm", "rectify")`` gives an independent 32-bit seed for each purpose, through
``numpy.random.SeedSequence`` (string keys are hashed to fixed integers, so the result does not
depend on Python's per-process string hashing).
"""

from __future__ import annotations

import zlib

import numpy as np


def _key(k: int | str) -> int:
    return int(k) if isinstance(k, (int, np.integer)) else zlib.crc32(str(k).encode())


def seed_sequence(base: int, *keys: int | str) -> np.random.SeedSequence:
    """The SeedSequence for ``keys`` under ``base`` (ints as they are, strings by CRC32)."""
    return np.random.SeedSequence([int(base), *(_key(k) for k in keys)])


def derive_seed(base: int, *keys: int | str) -> int:
    """A 32-bit seed for ``keys`` under ``base``, e.g. for ``torch.Generator().manual_seed``."""
    return int(seed_sequence(base, *keys).generate_state(1, dtype=np.uint32)[0])


def uniform(rng: np.random.Generator, low: float, high: float) -> float:
    """``rng.uniform(low, high)`` for one float: the same double from the same stream (numpy computes
    ``low + (high - low) * U`` with ``U = rng.random()``), at a third of the cost (~0.4 against
    ~1.2 us; the generators draw millions)."""
    return low + (high - low) * rng.random()


__all__ = ["derive_seed", "seed_sequence", "uniform"]
