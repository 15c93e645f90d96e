"""State (29) / action (8) layout, canonical quaternion signs and the no-obstacle sentinel."""

from __future__ import annotations

import numpy as np
import pytest

from neuroplan import codec
from neuroplan.codec import (
    ACTION_DIM,
    ACTION_HEADS,
    NO_OBSTACLE_VALUE,
    QUAT_REFERENCE,
    REDUCED_DIM,
    STATE,
    STATE_DIM,
    STATE_HEADS,
    canonical_quat,
    decode_action,
    decode_state,
    encode_action,
    encode_state,
    has_obstacle,
    reduce_state,
)


def _unit(v) -> np.ndarray:
    v = np.asarray(v, dtype=np.float64)
    return v / np.linalg.norm(v)


def _parts(rng: np.random.Generator, obstacle: bool = True) -> dict:
    ef_R = canonical_quat(rng.normal(size=4), QUAT_REFERENCE["ef_R"])
    yaw = rng.uniform(-np.pi, np.pi, size=2)
    return {
        "theta": rng.uniform(-2, 2, size=7),
        "mgt": 1.0,
        "ef_xyz": rng.uniform(-1, 1, size=3),
        "ef_R": ef_R,
        "g_xyz": rng.uniform(-1, 1, size=3),
        "g_R": np.array([0, 0, np.sin(yaw[0] / 2), abs(np.cos(yaw[0] / 2))]),
        "o_xyz": rng.uniform(-1, 1, size=3) if obstacle else None,
        "o_R": np.array([0, 0, np.sin(yaw[1] / 2), abs(np.cos(yaw[1] / 2))]) if obstacle else None,
    }


def test_dimensions() -> None:
    assert STATE_DIM == 29 and ACTION_DIM == 8 and REDUCED_DIM == 21
    assert len(codec.REDUCED_INDEX) == 21


@pytest.mark.parametrize("heads,dim", [(STATE_HEADS, STATE_DIM), (ACTION_HEADS, ACTION_DIM)])
def test_heads_cover_the_vector_exactly_once(heads, dim) -> None:
    covered = np.zeros(dim, dtype=int)
    for h in heads:
        covered[h.slice] += 1
    assert (covered == 1).all()
    assert [h.name for h in STATE_HEADS] == ["theta", "mgt", "ef_xyz", "ef_R", "g_xyz", "g_R", "o_xyz", "o_R"]
    assert all(h.size == 4 for h in STATE_HEADS if h.is_quaternion)


def test_state_round_trip() -> None:
    p = _parts(np.random.default_rng(0))
    s = encode_state(**p)
    assert s.shape == (29,) and s.dtype == np.float64
    d = decode_state(s)
    for name, value in p.items():
        np.testing.assert_allclose(d[name], np.atleast_1d(value), atol=1e-12, err_msg=name)
    assert has_obstacle(s)


def test_decode_state_batched() -> None:
    s = np.stack([encode_state(**_parts(np.random.default_rng(i))) for i in range(4)])[None]  # (1, 4, 29)
    d = decode_state(s)
    assert d["theta"].shape == (1, 4, 7) and d["mgt"].shape == (1, 4, 1) and d["o_R"].shape == (1, 4, 4)


def test_action_round_trip() -> None:
    dtheta = np.linspace(-0.06, 0.06, 7)
    a = encode_action(dtheta, -1)
    assert a.shape == (8,)
    d = decode_action(a)
    np.testing.assert_array_equal(d["dtheta"], dtheta)
    np.testing.assert_array_equal(d["dmgt"], [-1.0])
    assert decode_action(np.zeros((5, 8)))["dtheta"].shape == (5, 7)


def test_reduce_state_picks_ef_xyz_to_o_R() -> None:
    s = np.arange(29, dtype=np.float64)
    r = reduce_state(s)
    np.testing.assert_array_equal(r, np.arange(STATE["ef_xyz"].start, 29))
    batch = np.stack([s, s + 100])
    np.testing.assert_array_equal(reduce_state(batch)[1], np.arange(STATE["ef_xyz"].start, 29) + 100)
    assert reduce_state(np.zeros((3, 2, 29))).shape == (3, 2, 21)


def test_no_obstacle_sentinel() -> None:
    s = encode_state(**_parts(np.random.default_rng(1), obstacle=False))
    np.testing.assert_array_equal(s[STATE["o_xyz"].slice], [NO_OBSTACLE_VALUE] * 3)
    np.testing.assert_array_equal(s[STATE["o_R"].slice], [NO_OBSTACLE_VALUE] * 4)
    assert NO_OBSTACLE_VALUE == -2.0
    assert not has_obstacle(s)
    with_obs = encode_state(**_parts(np.random.default_rng(1)))
    flags = has_obstacle(np.stack([s, with_obs, s]))
    assert flags.tolist() == [False, True, False]
    # a single coordinate equal to -2 is still a real obstacle
    partial = with_obs.copy()
    partial[STATE["o_xyz"].start] = -2.0
    assert has_obstacle(partial)


def test_canonical_quat_sign_and_norm() -> None:
    rng = np.random.default_rng(2)
    q = rng.normal(size=(50, 4))
    c = canonical_quat(q)
    np.testing.assert_allclose(np.linalg.norm(c, axis=-1), 1.0)
    assert (c[:, 3] >= 0).all()
    np.testing.assert_allclose(canonical_quat(-q), c)


def test_q_and_minus_q_encode_the_same_state() -> None:
    p = _parts(np.random.default_rng(3))
    flipped = {**p, **{k: -p[k] for k in ("ef_R", "g_R", "o_R")}}
    np.testing.assert_allclose(encode_state(**p), encode_state(**flipped))
    scaled = {**p, "ef_R": 3.0 * p["ef_R"]}
    np.testing.assert_allclose(encode_state(**scaled), encode_state(**p))


def test_ef_R_uses_magnet_down_reference() -> None:
    """Magnet-down poses have w ~ 0; the reference (1,0,0,0) keeps their sign stable, not w >= 0."""
    assert QUAT_REFERENCE["ef_R"] == (1.0, 0.0, 0.0, 0.0)
    assert QUAT_REFERENCE["g_R"] == QUAT_REFERENCE["o_R"] == (0.0, 0.0, 0.0, 1.0)
    p = _parts(np.random.default_rng(4))
    for w in (1e-4, -1e-4):  # just either side of the w = 0 boundary
        down = _unit([-0.99, 0.05, 0.0, w])
        s = encode_state(**{**p, "ef_R": down})
        ef = s[STATE["ef_R"].slice]
        assert ef[0] > 0.9, ef  # x component positive: same sign both sides of w = 0
        np.testing.assert_allclose(ef, -down)
    # the yaw-only cube uses w >= 0
    g = encode_state(**{**p, "g_R": np.array([0, 0, 0.6, -0.8])})[STATE["g_R"].slice]
    np.testing.assert_allclose(g, [0, 0, -0.6, 0.8])


def test_encode_state_packs_by_head_and_rejects_a_wrong_size() -> None:
    p = _parts(np.random.default_rng(1))
    s = encode_state(**p)
    for head in codec.STATE_HEADS:  # each value lands in its head's slots, whatever its input type
        if not head.is_quaternion:
            assert (
                s[head.slice].tolist() == np.atleast_1d(np.asarray(p[head.name], dtype=np.float64)).tolist()
            )
    assert (
        encode_state(**{k: tuple(np.atleast_1d(v)) if k != "mgt" else v for k, v in p.items()}) == s
    ).all()
    with pytest.raises(ValueError, match="ef_xyz has 2 values, not 3"):
        encode_state(**{**p, "ef_xyz": np.zeros(2)})
