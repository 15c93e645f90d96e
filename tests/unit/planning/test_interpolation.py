"""Straight-line baseline and fixed-count resampling."""

from __future__ import annotations

import numpy as np
import pytest

from neuroplan.planning import interpolate, path_length, resample


def test_interpolate_by_step() -> None:
    s, g = np.zeros(7), np.array([0.5, -0.25, 0, 0, 0, 0, 0.1])
    out = interpolate(s, g, dq_max=0.0625)
    assert out.shape == (9, 7)
    np.testing.assert_array_equal(out[0], s)
    np.testing.assert_array_equal(out[-1], g)
    assert np.max(np.abs(np.diff(out, axis=0))) <= 0.0625 + 1e-12
    # Straight: every row is on the segment s -> g.
    frac = out[:, 0] / 0.5
    np.testing.assert_allclose(out, s + frac[:, None] * (g - s), atol=1e-12)


def test_interpolate_by_count_and_argument_errors() -> None:
    s, g = np.zeros(7), np.ones(7)
    out = interpolate(s, g, n=5)
    np.testing.assert_allclose(out[:, 3], [0, 0.25, 0.5, 0.75, 1.0])
    with pytest.raises(ValueError):
        interpolate(s, g)
    with pytest.raises(ValueError):
        interpolate(s, g, dq_max=0.1, n=3)
    with pytest.raises(TypeError):
        interpolate(s, g, 0.1)  # keyword-only: a count can never be taken for a step


def test_resample_even_arc_length() -> None:
    path = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 0.0], [1.0, 2.0]])  # length 3, duplicate inside
    out = resample(path, 4)
    np.testing.assert_allclose(out, [[0, 0], [1, 0], [1, 1], [1, 2]], atol=1e-12)
    assert path_length(out) == pytest.approx(3.0)
    same = resample(np.zeros((3, 7)), 6)
    assert same.shape == (6, 7) and not same.any()
    with pytest.raises(ValueError):
        resample(path, 1)
