"""The one place that defines the state and action vector layouts (SPEC §3).

Quaternions are stored as ``(x, y, z, w)`` -- PyBullet's convention -- with a canonical sign so
that ``q`` and ``-q`` are a single target: the sign that makes ``q . ref >= 0`` for the head's
reference ``QUAT_REFERENCE[head]``. For the yaw-only cube and box that is ``w >= 0``. For the end
effector it is the magnet-down pose ``(1, 0, 0, 0)``: with ``w >= 0`` every goal pose (magnet down,
``w ~ 0``) would sit on the sign boundary and flip between ``q`` and ``-q``.
"No obstacle" is the sentinel ``[-2] * 7`` in the ``o_xyz`` + ``o_R`` slots.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal, TypeVar

import numpy as np

LossKind = Literal["mse", "bce", "chordal"]
Num = TypeVar("Num")  # a float, or an array or tensor (elementwise arithmetic)


@dataclass(frozen=True)
class Head:
    """A named sub-vector of the state or action vector."""

    name: str
    start: int
    size: int
    unit: str
    loss: LossKind

    @property
    def slice(self) -> slice:
        return slice(self.start, self.start + self.size)

    @property
    def is_quaternion(self) -> bool:
        return self.loss == "chordal"


def _layout(spec: list[tuple[str, int, str, LossKind]]) -> tuple[Head, ...]:
    heads, start = [], 0
    for name, size, unit, loss in spec:
        heads.append(Head(name, start, size, unit, loss))
        start += size
    return tuple(heads)


STATE_HEADS: tuple[Head, ...] = _layout(
    [
        ("theta", 7, "rad", "mse"),
        ("mgt", 1, "0/1", "bce"),
        ("ef_xyz", 3, "m", "mse"),
        ("ef_R", 4, "quat xyzw", "chordal"),
        ("g_xyz", 3, "m", "mse"),
        ("g_R", 4, "quat xyzw", "chordal"),
        ("o_xyz", 3, "m", "mse"),
        ("o_R", 4, "quat xyzw", "chordal"),
    ]
)
ACTION_HEADS: tuple[Head, ...] = _layout(
    [
        ("dtheta", 7, "rad", "mse"),
        ("dmgt", 1, "-1/0/1", "mse"),
    ]
)
STATE_DIM = sum(h.size for h in STATE_HEADS)  # 29
ACTION_DIM = sum(h.size for h in ACTION_HEADS)  # 8
STATE = {h.name: h for h in STATE_HEADS}
ACTION = {h.name: h for h in ACTION_HEADS}

# Components the action sets directly; the IM sees the next state without them.
ACTION_SET_HEADS = ("theta", "mgt")
REDUCED_HEADS: tuple[Head, ...] = tuple(h for h in STATE_HEADS if h.name not in ACTION_SET_HEADS)
REDUCED_INDEX = np.concatenate([np.arange(h.start, h.start + h.size) for h in REDUCED_HEADS])
REDUCED_DIM = len(REDUCED_INDEX)  # 21

NO_OBSTACLE_VALUE = -2.0
# The iiwa's joint limits (rad, SPEC §2; the URDF's, which a test compares with the simulator's).
# A planner's theta must stay inside them to be executable.
THETA_UPPER = np.array(
    [2.96705972839, 2.09439510239, 2.96705972839, 2.09439510239, 2.96705972839, 2.09439510239, 3.05432619099]
)
THETA_LOWER = -THETA_UPPER
OBSTACLE_SLICE = slice(STATE["o_xyz"].start, STATE["o_R"].start + STATE["o_R"].size)
QUAT_HEADS = tuple(h for h in STATE_HEADS if h.is_quaternion)


W_UP = (0.0, 0.0, 0.0, 1.0)
QUAT_REFERENCE = {"ef_R": (1.0, 0.0, 0.0, 0.0), "g_R": W_UP, "o_R": W_UP}
_SENTINEL = {name: [NO_OBSTACLE_VALUE] * STATE[name].size for name in ("o_xyz", "o_R")}


def _unit_quat(q, ref: tuple[float, float, float, float]) -> list[float]:
    """Four plain floats: ``q`` (4,) normalised, signed so that ``q . ref >= 0``.

    The simulator's hot path: scalar arithmetic beats ufunc dispatch on four numbers."""
    x, y, z, w = map(float, q)
    inv = 1.0 / math.sqrt(x * x + y * y + z * z + w * w)
    if (x * ref[0] + y * ref[1] + z * ref[2] + w * ref[3]) < 0:
        inv = -inv
    return [x * inv, y * inv, z * inv, w * inv]


def rotation_rows(x: Num, y: Num, z: Num, w: Num) -> tuple[tuple[Num, Num, Num], ...]:
    """The three rows of the rotation matrix of the unit quaternion ``(x, y, z, w)``.

    Written once for every caller: plain floats, or numpy arrays / torch tensors of one shape
    (the formula is elementwise, so each entry has that shape).
    """
    return (
        (1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)),
        (2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)),
        (2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)),
    )


def canonical_quat(q: np.ndarray, ref: tuple[float, float, float, float] = W_UP) -> np.ndarray:
    """Normalise ``q`` (..., 4) xyzw and pick the sign with ``q . ref >= 0`` (default: ``w >= 0``)."""
    q = np.asarray(q, dtype=np.float64)
    if q.shape == (4,):
        return np.array(_unit_quat(q.tolist(), ref))
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    return np.where((q @ np.asarray(ref))[..., None] < 0, -q, q)


def encode_state(
    theta: np.ndarray,
    mgt: float,
    ef_xyz: np.ndarray,
    ef_R: np.ndarray,
    g_xyz: np.ndarray,
    g_R: np.ndarray,
    o_xyz: np.ndarray | None,
    o_R: np.ndarray | None,
) -> np.ndarray:
    """Pack named components into a (29,) float64 state; ``o_xyz=None`` means no obstacle."""
    # Plain floats per head, joined in STATE_HEADS order into one array: 4.6 us against 6.8 us for
    # slice assignments, with the same doubles (float64 arithmetic either way).
    parts = {
        "theta": np.asarray(theta, dtype=np.float64).reshape(STATE["theta"].size).tolist(),
        "mgt": [float(mgt)],
        "ef_xyz": list(map(float, ef_xyz)),
        "ef_R": _unit_quat(ef_R, QUAT_REFERENCE["ef_R"]),
        "g_xyz": list(map(float, g_xyz)),
        "g_R": _unit_quat(g_R, QUAT_REFERENCE["g_R"]),
    }
    if o_xyz is None:
        parts["o_xyz"], parts["o_R"] = _SENTINEL["o_xyz"], _SENTINEL["o_R"]
    else:
        parts["o_xyz"], parts["o_R"] = list(map(float, o_xyz)), _unit_quat(o_R, QUAT_REFERENCE["o_R"])
    values: list[float] = []
    for head in STATE_HEADS:
        part = parts[head.name]
        if len(part) != head.size:
            raise ValueError(f"encode_state: {head.name} has {len(part)} values, not {head.size}")
        values += part
    return np.array(values)


def decode_state(s: np.ndarray) -> dict[str, np.ndarray]:
    """Split a (..., 29) state into named (..., size) arrays."""
    return {h.name: s[..., h.slice] for h in STATE_HEADS}


def encode_action(dtheta: np.ndarray, dmgt: float) -> np.ndarray:
    """Pack a (8,) action."""
    a = np.empty(ACTION_DIM, dtype=np.float64)
    a[ACTION["dtheta"].slice] = dtheta
    a[ACTION["dmgt"].slice] = dmgt
    return a


def decode_action(a: np.ndarray) -> dict[str, np.ndarray]:
    """Split a (..., 8) action into named arrays."""
    return {h.name: a[..., h.slice] for h in ACTION_HEADS}


SENTINEL_TOL = 1e-6  # a slot within this of the sentinel is the sentinel


def has_obstacle(s):
    """(...,) bool: whether the state's obstacle slot holds a real pose; ``s`` (..., 29) is a numpy
    array or a torch tensor (the result is of the same kind)."""
    return ~(abs(s[..., OBSTACLE_SLICE] - NO_OBSTACLE_VALUE) < SENTINEL_TOL).all(axis=-1)


def reduce_state(s: np.ndarray) -> np.ndarray:
    """(..., 29) -> (..., 21): drop the components the action sets directly (IM input)."""
    return s[..., REDUCED_INDEX]
