"""Forward model ``FM(s_t, a_t) -> s_{t+1}`` (SPEC §5): shared MLP trunk, one head per state head.

Output parametrisation (why: one env step changes every component only a little, so predicting the
*change* in units of its training spread turns a tiny target into an O(1) one, and an untrained model
already predicts "nothing moves" instead of noise):

- ``theta``: ``theta_t + dtheta_cmd + correction``. Without contact the commanded step is (nearly)
  realised, so the head only learns the deviation -- which is exactly the collision effect.
- ``ef_xyz``, ``g_xyz``, ``o_xyz``: ``x_t + delta``.
- ``ef_R``, ``g_R``, ``o_R``: ``normalise(q_t + delta)``: unit norm, sign not canonicalised (the
  chordal loss and the geodesic angle are sign-invariant; use :func:`neuroplan.codec.canonical_quat`
  where a canonical sign matters).
- ``mgt``: a LOGIT straight from its head; :meth:`ForwardModel.predict_state` applies the sigmoid.

Each ``delta`` is ``mean_r + std_r * head_output`` with per-element residual statistics ``(mean_r,
std_r)`` from the training split (buffers, saved in checkpoints). The last layer of every head starts
at zero, so training starts from the identity dynamics.

The cube moves only while attached or pushed, yet its residual spread comes from those rows. With
``cube_gate`` the ``g_xyz`` and ``g_R`` changes are multiplied by ``sigmoid(gate)``, one learned logit
per row from the trunk: the model can switch the cube's change off and copy a resting cube exactly,
instead of having to output an exact zero on a scale set by the moving cubes.

With ``collision_weight > 0`` the trunk also feeds a collision head: one logit of
``p(collided | s_t, a_t)``, trained with BCE on the simulator's own ``collided`` label (SPEC §11). It
is self-supervision from the robot's interaction, and it gives rectification (TM6) a gradient *away*
from the box instead of only "the arm stopped here".

Obstacle presence never changes within a step, so rows whose input carries the "no obstacle"
sentinel get the sentinel ``-2`` back in all seven obstacle slots, exactly; those slots are then not
unit quaternions (the losses normalise both sides, so they score 0).
"""

from __future__ import annotations

import numpy as np
import torch
import torch.nn.functional as nnf
from torch import Tensor, nn

from neuroplan.codec import (
    ACTION,
    ACTION_DIM,
    NO_OBSTACLE_VALUE,
    OBSTACLE_SLICE,
    STATE,
    STATE_DIM,
    STATE_HEADS,
    has_obstacle,
)
from neuroplan.config import FMConfig
from neuroplan.models.normalization import (
    INPUT_STD_FLOOR,
    RESIDUAL_STD_FLOOR,
    Normalizer,
    make_activation,
    mlp,
    moments,
)

_MAX_HEAD = max(h.size for h in STATE_HEADS)
CUBE_GATE_INIT_LOGIT = -4.0  # sigmoid = 0.018
_THETA, _MGT, _DTHETA = STATE["theta"].slice, STATE["mgt"].slice, ACTION["dtheta"].slice
_O_COLS = np.arange(OBSTACLE_SLICE.start, OBSTACLE_SLICE.stop)
_O_COLS_T = torch.as_tensor(_O_COLS)
_CUBE_COLS = torch.as_tensor([i for h in ("g_xyz", "g_R") for i in range(STATE_DIM)[STATE[h].slice]])


def _base(s: Tensor, a: Tensor) -> Tensor:
    """Residual base (N, 29): ``s`` with ``theta + dtheta_cmd`` and the mgt slot zeroed."""
    base = s.clone()
    base[..., _THETA] = s[..., _THETA] + a[..., _DTHETA]
    base[..., _MGT] = 0.0
    return base


def _residual_target(s: np.ndarray, a: np.ndarray, s_next: np.ndarray) -> np.ndarray:
    """What the de-normalised heads must output: (N, 29) ``s_next - base``, quaternions sign-aligned.

    Aligning ``s_next``'s quaternion to the sign of ``s``'s before subtracting keeps a canonical-sign
    flip (w crossing 0) from looking like a jump of length ~2 and inflating the residual spread.
    """
    base = _base(torch.as_tensor(s), torch.as_tensor(a)).numpy()
    tgt = np.array(s_next, dtype=np.float64, copy=True)
    for h in STATE_HEADS:
        if h.is_quaternion:
            sign = np.sign(np.sum(s[:, h.slice] * tgt[:, h.slice], axis=1, keepdims=True))
            tgt[:, h.slice] *= np.where(sign == 0, 1.0, sign)
    return tgt - base


class ForwardModel(nn.Module):
    """``forward(s (B,29), a (B,8)) -> (B,29)`` raw next state (mgt a logit, unit quaternions)."""

    kind = "fm"

    def __init__(self, cfg: FMConfig) -> None:
        super().__init__()
        self.cfg = cfg
        self.in_norm = Normalizer(STATE_DIM + ACTION_DIM)
        self.res_norm = Normalizer(STATE_DIM)
        self.trunk, d = mlp(STATE_DIM + ACTION_DIM, cfg.trunk, cfg.activation)
        n_heads, hh = len(STATE_HEADS), int(cfg.head_hidden)
        # All heads' hidden layers as one Linear (same maths and init as separate ones, one matmul).
        self.head_hidden = nn.Linear(d, n_heads * hh)
        self.head_act = make_activation(cfg.activation)
        # Output layers as one (heads, hidden, max_size) tensor: a batched matmul instead of 8 tiny
        # ones; zero init = identity dynamics at the start (see module docstring).
        self.head_w = nn.Parameter(torch.zeros(n_heads, hh, _MAX_HEAD))
        self.head_b = nn.Parameter(torch.zeros(n_heads, _MAX_HEAD))
        flat = [i * _MAX_HEAD + j for i, h in enumerate(STATE_HEADS) for j in range(h.size)]
        self.register_buffer("_flat_index", torch.tensor(flat), persistent=False)
        # The gate starts nearly shut for every row (zero weights): most cubes rest, so "copy the
        # cube" is the right start, and the moving rows open it. Half open (logit 0) trained to
        # g_R errors ~5x larger on the default profile (docs/DECISIONS.md).
        self.cube_gate = nn.Linear(d, 1) if cfg.cube_gate else None
        self.collision = nn.Linear(d, 1) if cfg.collision_weight > 0 else None
        if self.cube_gate is not None:
            nn.init.zeros_(self.cube_gate.weight)
            nn.init.constant_(self.cube_gate.bias, CUBE_GATE_INIT_LOGIT)

    @torch.no_grad()
    def fit_normalization(self, s: np.ndarray, a: np.ndarray, s_next: np.ndarray) -> ForwardModel:
        """Set input and residual statistics from the training split: (N,29), (N,8), (N,29)."""
        s, a, s_next = (np.asarray(x, dtype=np.float64) for x in (s, a, s_next))
        self.in_norm.fit(np.concatenate([s, a], axis=1), INPUT_STD_FLOOR)
        res = _residual_target(s, a, s_next)  # (N, 29)
        mean, std = (t.double() for t in _moments_or_default(res, RESIDUAL_STD_FLOOR))
        # Obstacle residuals only from rows that have an obstacle: sentinel rows are passed through
        # and would only pull the spread towards 0.
        with_obs = has_obstacle(torch.as_tensor(s)).numpy()
        o_mean, o_std = _moments_or_default(res[with_obs][:, _O_COLS], RESIDUAL_STD_FLOOR)
        mean[_O_COLS_T], std[_O_COLS_T] = o_mean.double(), o_std.double()
        mean[_MGT], std[_MGT] = 0.0, 1.0  # the mgt slot is a plain logit
        self.res_norm.set_stats(mean.float(), std.float())
        return self

    def _features(self, s2: Tensor, a2: Tensor) -> Tensor:  # (N, 29), (N, 8) -> (N, d)
        return self.trunk(self.in_norm(torch.cat([s2, a2], dim=-1)))

    def collision_logit(self, s: Tensor, a: Tensor) -> Tensor:  # (..., 29), (..., 8) -> (...,)
        """Logit of ``p(collided | s, a)``: the step ``a`` from ``s`` touches the obstacle."""
        if self.collision is None:
            raise ValueError("this FM has no collision head; train it with fm.collision_weight > 0")
        z = self._features(s.reshape(-1, STATE_DIM), a.reshape(-1, ACTION_DIM))
        return self.collision(z).reshape(s.shape[:-1])

    def forward_with_collision(self, s: Tensor, a: Tensor) -> tuple[Tensor, Tensor | None]:
        """``(forward(s, a), collision logit (...,) or None)`` from one trunk pass."""
        lead = s.shape[:-1]
        s2, a2 = s.reshape(-1, STATE_DIM), a.reshape(-1, ACTION_DIM)
        z = self._features(s2, a2)  # (N, d)
        logit = self.collision(z).reshape(lead) if self.collision is not None else None
        return self._heads(s2, a2, z).reshape(*lead, STATE_DIM), logit

    def forward(self, s: Tensor, a: Tensor) -> Tensor:  # (..., 29), (..., 8) -> (..., 29)
        lead = s.shape[:-1]
        s2, a2 = s.reshape(-1, STATE_DIM), a.reshape(-1, ACTION_DIM)
        return self._heads(s2, a2, self._features(s2, a2)).reshape(*lead, STATE_DIM)

    def _heads(self, s2: Tensor, a2: Tensor, z: Tensor) -> Tensor:  # (N, 29), (N, 8), (N, d) -> (N, 29)
        h = self.head_act(self.head_hidden(z))  # (N, H * hh)
        h = h.view(h.shape[0], self.head_w.shape[0], -1)  # (N, H, hh)
        out = torch.einsum("nhk,hkm->nhm", h, self.head_w) + self.head_b  # (N, H, max_size)
        out = out.flatten(1).index_select(1, self._flat_index)  # (N, 29) head-ordered = state order
        delta = self.res_norm.inverse(out)  # (N, 29)
        if self.cube_gate is not None:
            scale = torch.ones_like(delta)
            scale[:, _CUBE_COLS] = torch.sigmoid(self.cube_gate(z))  # (N, 1) broadcast over 7 columns
            delta = delta * scale
        y = _base(s2, a2) + delta  # (N, 29)
        parts = []
        for hd in STATE_HEADS:
            part = y[:, hd.slice]
            parts.append(nnf.normalize(part, dim=-1) if hd.is_quaternion else part)
        y = torch.cat(parts, dim=-1)
        keep = has_obstacle(s2).unsqueeze(-1)  # (N, 1)
        o = torch.where(keep, y[:, OBSTACLE_SLICE], torch.full_like(y[:, OBSTACLE_SLICE], NO_OBSTACLE_VALUE))
        return torch.cat([y[:, : OBSTACLE_SLICE.start], o, y[:, OBSTACLE_SLICE.stop :]], dim=-1)

    def predict_state(self, s: Tensor, a: Tensor) -> Tensor:  # (..., 29), (..., 8) -> (..., 29)
        """Like :meth:`forward` but with ``mgt`` as a probability (sigmoid of the logit)."""
        y = self.forward(s, a)
        return torch.cat([y[..., : _MGT.start], torch.sigmoid(y[..., _MGT]), y[..., _MGT.stop :]], dim=-1)


def _moments_or_default(x: np.ndarray, floor: float) -> tuple[Tensor, Tensor]:
    """Column mean/std of (N, D) ``x``; ``(0, floor)`` when ``x`` has no rows."""
    if x.shape[0] == 0:
        return torch.zeros(x.shape[1]), torch.full((x.shape[1],), floor)
    return moments(x, floor)
