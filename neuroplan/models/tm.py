"""Trajectory model (TM): a GRU stack that maps ``(s_0, s_T)`` to the intermediate states (SPEC §5).

Architecture (paper Fig. 1): the normalised query ``(s_0, s_T)`` (58) is fed at *every* one of the
``n_timesteps`` steps into an ``n_gru``-layer GRU of width ``d_gru``; a shared ``tanh`` layer of width
``d_shared`` follows, then one time-distributed linear head per state sub-vector (``codec.STATE_HEADS``).

Output parameterisation (a design decision; the paper does not fix it):

- ``theta``, ``ef_xyz`` and ``ef_R`` are predicted as a *residual* on the start->goal blend
  ``b_t = (1 - a_t) x_0 + a_t x_T`` with ``a_t = t / T`` (``T = n_timesteps + 1``); for ``ef_R`` the blend
  is a normalised lerp on sign-aligned quaternions. The residual heads start near zero, so an untrained
  TM already proposes an evenly spaced joint-space line; training has to *earn* any deviation. This
  removes the trivial "learn where start and goal are" phase without constraining the solution space.
  With ``plain_output=1`` (``tm.output: plain``, an ablation) these heads predict the values
  themselves, from a standard initialisation, as the paper's figure draws it.
- ``g_xyz``, ``g_R``, ``o_xyz``, ``o_R`` are copies of ``s_0``'s values plus a small learned residual: the
  scene does not move during a reach, so the model should not spend capacity re-deriving it. The
  "no obstacle" sentinel (-2) is returned exactly for queries without obstacle (as the FM does), so
  those 7 slots are the only non-unit "quaternions" in the output.
- ``mgt`` is a plain logit head (biased towards "off": the expert switches on only at ``s_T``).
- Every quaternion slot is normalised to unit length.
- ``theta`` is kept inside the joint limits by :func:`soft_bound`: the identity up to
  ``LIMIT_MARGIN`` from a limit, then a smooth (C1) saturation towards it. A plan is
  executable as predicted (the simulator never has to clip it), and the gradient never vanishes.
"""

from __future__ import annotations

import numpy as np
import torch
from torch import nn

from neuroplan.codec import (
    NO_OBSTACLE_VALUE,
    OBSTACLE_SLICE,
    STATE,
    STATE_DIM,
    STATE_HEADS,
    THETA_LOWER,
    THETA_UPPER,
    has_obstacle,
    rotation_rows,
)
from neuroplan.models.normalization import INPUT_STD_FLOOR, Normalizer

_BLEND_HEADS = ("theta", "ef_xyz", "ef_R")
_COPY_HEADS = ("g_xyz", "g_R", "o_xyz", "o_R")
CONFIG_KEYS = ("n_gru", "d_gru", "d_shared", "n_timesteps", "obstacle_matrix", "plain_output")
# Later constructor arguments, stored only when set: a checkpoint without them is one built with 0,
# and every earlier model's checkpoint keeps its bytes.
OPTIONAL_KEYS = ("obstacle_line",)
_O_XYZ, _O_R, _EF = STATE["o_xyz"].slice, STATE["o_R"].slice, STATE["ef_xyz"].slice
LINE_POINTS = 8  # tm.obstacle_input "line": points on the start -> goal EE segment seen from the box
_RESIDUAL_INIT_SCALE = 1e-3  # residual heads start at the blend / copy (a smooth, evenly spaced path)
_MGT_INIT_BIAS = -3.0  # sigmoid(-3) ~ 0.05: magnet off along the path
LIMIT_MARGIN = 0.05  # rad: theta is the prediction itself this far inside the joint limits


def soft_bound(x: torch.Tensor, lo: torch.Tensor, hi: torch.Tensor, margin: float) -> torch.Tensor:
    """``x`` (..., D) mapped into [lo, hi] per slot, the identity on [lo + m, hi - m].

    Beyond ``b = hi - m``: ``b + m * u / (1 + u)`` with ``u = (x - b) / m`` (value and slope continuous;
    symmetrically below ``lo + m``). The algebraic saturation's slope decays only as ``1 / (1 + u)^2``
    (tanh's as ``exp(-2u)``), so a prediction far beyond a limit is still pulled back.
    """
    a, b = lo + margin, hi - margin
    u_over = (x - b).clamp_min(0) / margin
    u_under = (a - x).clamp_min(0) / margin
    return torch.where(
        x > b, b + margin * u_over / (1 + u_over), torch.where(x < a, a - margin * u_under / (1 + u_under), x)
    )


def quat_matrix_t(q: torch.Tensor) -> torch.Tensor:
    """Unit quaternions (..., 4) xyzw -> rotation matrices (..., 3, 3)."""
    rows = rotation_rows(*q.unbind(-1))
    return torch.stack([torch.stack(r, dim=-1) for r in rows], dim=-2)


def obstacle_matrix_features(s0: torch.Tensor) -> torch.Tensor:
    """(B, 29) -> (B, 9): the box's rotation matrix (its axes in the robot frame), zero without a box.

    The box size is constant, so its corners ``c + R (±h)`` are a fixed *linear* function of the
    centre (already in the state) and these nine numbers: a linear input layer sees the box's
    geometry directly, where a quaternion reaches it only through products of its components.
    """
    R = quat_matrix_t(_normalise_quat(s0[:, _O_R])).flatten(1)  # (B, 9)
    return torch.where(has_obstacle(s0)[:, None], R, torch.zeros_like(R))


def obstacle_line_features(s0: torch.Tensor, sT: torch.Tensor, points: int) -> torch.Tensor:
    """(B, 29) x 2 -> (B, 3 * points): where the way runs past the box, in the box's own frame.

    ``points`` points ``p_k`` spaced evenly (at (k + 1/2) / points) on the segment from the start EE
    to the goal EE, each as ``|R^T (p_k - c)|`` per box axis (c, R: the box's centre and rotation).
    The absolute value makes the features the same for the box's symmetric poses (a box turned
    by 180 degrees about an axis is the same box), and a point lies inside the box exactly when all
    three are below the (constant) half-extents: a threshold a first layer can learn. Zero without
    a box. The centre + rotation encodings give the box's pose; this one gives its pose *relative to
    the query*, which is what a detour depends on.
    """
    frac = (torch.arange(points, dtype=s0.dtype, device=s0.device) + 0.5) / points  # (K,)
    p = s0[:, None, _EF] + frac[None, :, None] * (sT[:, None, _EF] - s0[:, None, _EF])  # (B, K, 3)
    R = quat_matrix_t(_normalise_quat(s0[:, _O_R]))  # (B, 3, 3), columns: the box axes
    local = torch.einsum("bij,bki->bkj", R, p - s0[:, None, _O_XYZ]).abs().flatten(1)  # (B, 3K)
    return torch.where(has_obstacle(s0)[:, None], local, torch.zeros_like(local))


def _normalise_quat(q: torch.Tensor) -> torch.Tensor:
    """(..., 4) -> unit quaternions; eps keeps a zero vector from producing NaN."""
    return q / q.norm(dim=-1, keepdim=True).clamp_min(1e-8)


class TrajectoryModel(nn.Module):
    """``TM(s_0, s_T) -> (ŝ_1 ... ŝ_{T-1})`` raw (mgt logit, unit quaternions)."""

    def __init__(
        self,
        n_gru: int,
        d_gru: int,
        d_shared: int,
        n_timesteps: int,
        obstacle_matrix: int = 0,
        plain_output: int = 0,
        obstacle_line: int = 0,
    ) -> None:
        super().__init__()
        self.n_gru, self.d_gru, self.d_shared, self.n_timesteps = n_gru, d_gru, d_shared, n_timesteps
        self.obstacle_matrix = int(obstacle_matrix)  # 1: the box's rotation matrix is an extra input
        self.plain_output = int(plain_output)  # 1: theta / ef heads predict values, not a residual
        self.obstacle_line = int(obstacle_line)  # K > 0: obstacle_line_features with K points
        in_dim = 2 * STATE_DIM + 9 * self.obstacle_matrix + 3 * self.obstacle_line  # 58 (+ 9) (+ 3K)
        # Input normalisation from training statistics; buffers so they travel in the state dict.
        self.in_norm = Normalizer(in_dim)
        self.gru = nn.GRU(in_dim, d_gru, num_layers=n_gru, batch_first=True)
        self.shared = nn.Linear(d_gru, d_shared)
        self.heads = nn.ModuleDict({h.name: nn.Linear(d_shared, h.size) for h in STATE_HEADS})
        residual_heads = _COPY_HEADS if self.plain_output else (*_BLEND_HEADS, *_COPY_HEADS)
        with torch.no_grad():
            for name in residual_heads:
                self.heads[name].weight.mul_(_RESIDUAL_INIT_SCALE)
                self.heads[name].bias.zero_()
            self.heads["mgt"].bias.fill_(_MGT_INIT_BIAS)
        # a_t = t / T for t = 1 .. T-1 (T = n_timesteps + 1): evenly spaced blend weights.
        alpha = torch.arange(1, n_timesteps + 1, dtype=torch.float32) / (n_timesteps + 1)
        self.register_buffer("alpha", alpha.view(1, n_timesteps, 1), persistent=False)
        self.register_buffer("theta_lo", torch.as_tensor(THETA_LOWER, dtype=torch.float32), persistent=False)
        self.register_buffer("theta_hi", torch.as_tensor(THETA_UPPER, dtype=torch.float32), persistent=False)

    def config(self) -> dict[str, int]:
        """Constructor arguments (stored in the checkpoint)."""
        return {k: getattr(self, k) for k in CONFIG_KEYS} | {
            k: getattr(self, k) for k in OPTIONAL_KEYS if getattr(self, k)
        }

    @classmethod
    def from_config(cls, cfg: dict) -> TrajectoryModel:
        """Rebuild from :meth:`config`'s dict (checkpoint builder); extra keys are ignored."""
        # Older checkpoints lack the later keys; 0 is what they were built with.
        return cls(**{k: int(cfg.get(k, 0)) for k in (*CONFIG_KEYS, *OPTIONAL_KEYS)})

    @torch.no_grad()
    def set_normalisation(self, s0: np.ndarray | torch.Tensor, sT: np.ndarray | torch.Tensor) -> None:
        """Store input statistics from the training queries ``s0``, ``sT`` (N, 29) (floored std)."""
        s0_t, sT_t = (torch.as_tensor(np.asarray(s, dtype=np.float64)) for s in (s0, sT))
        self.in_norm.fit(self._inputs(s0_t, sT_t).numpy(), INPUT_STD_FLOOR)  # (N, in)

    def _inputs(self, s0: torch.Tensor, sT: torch.Tensor) -> torch.Tensor:
        """(B, 29) x 2 -> (B, 58 [+ 9] [+ 3K]) un-normalised model input."""
        parts = [s0, sT] + ([obstacle_matrix_features(s0)] if self.obstacle_matrix else [])
        if self.obstacle_line:
            parts.append(obstacle_line_features(s0, sT, self.obstacle_line))
        return torch.cat(parts, dim=-1)

    def forward(self, s0: torch.Tensor, sT: torch.Tensor) -> torch.Tensor:
        """``s0``, ``sT`` (B, 29) -> raw trajectory (B, T-1, 29)."""
        s0 = s0.to(self.in_norm.mean)
        sT = sT.to(self.in_norm.mean)
        x = self.in_norm(self._inputs(s0, sT))  # (B, in)
        x = x.unsqueeze(1).expand(-1, self.n_timesteps, -1)  # (B, T-1, in), same input every step
        h, _ = self.gru(x)  # (B, T-1, d_gru)
        z = torch.tanh(self.shared(h))  # (B, T-1, d_shared)
        a = self.alpha  # (1, T-1, 1)
        parts: list[torch.Tensor] = []
        for head in STATE_HEADS:
            r = self.heads[head.name](z)  # (B, T-1, size)
            sl = STATE[head.name].slice
            x0, xT = s0[:, None, sl], sT[:, None, sl]  # (B, 1, size)
            if head.name in _BLEND_HEADS and self.plain_output:
                y = soft_bound(r, self.theta_lo, self.theta_hi, LIMIT_MARGIN) if head.name == "theta" else r
            elif head.name in _BLEND_HEADS:
                if head.is_quaternion:
                    # Sign-align so the lerp takes the short way (q and -q are one rotation).
                    sign = torch.where((x0 * xT).sum(-1, keepdim=True) < 0, -1.0, 1.0)
                    xT = xT * sign
                y = (1 - a) * x0 + a * xT + r
                if head.name == "theta":
                    y = soft_bound(y, self.theta_lo, self.theta_hi, LIMIT_MARGIN)
            elif head.name in _COPY_HEADS:
                y = x0 + r
            else:
                y = r
            parts.append(_normalise_quat(y) if head.is_quaternion else y)
        out = torch.cat(parts, dim=-1)  # (B, T-1, 29)
        # Like the FM: a query without obstacle gets the exact sentinel back in all 7 obstacle slots,
        # so the IM/FM see the input layout they were trained on (those slots are then not unit).
        keep = has_obstacle(s0)[:, None, None]  # (B, 1, 1)
        o = torch.where(
            keep, out[..., OBSTACLE_SLICE], torch.full_like(out[..., OBSTACLE_SLICE], NO_OBSTACLE_VALUE)
        )
        return torch.cat([out[..., : OBSTACLE_SLICE.start], o, out[..., OBSTACLE_SLICE.stop :]], dim=-1)

    def predict_states(self, s0: torch.Tensor, sT: torch.Tensor) -> torch.Tensor:
        """Like :meth:`forward` with the mgt slot as a probability (B, T-1, 29)."""
        return logits_to_probs(self.forward(s0, sT))


def logits_to_probs(s_raw: torch.Tensor) -> torch.Tensor:
    """(..., 29) raw states -> same with ``mgt = sigmoid(logit)`` (out of place)."""
    sl = STATE["mgt"].slice
    return torch.cat([s_raw[..., : sl.start], torch.sigmoid(s_raw[..., sl]), s_raw[..., sl.stop :]], dim=-1)


__all__ = ["TrajectoryModel", "logits_to_probs"]
