"""Rectification of a predicted trajectory through the frozen FM/IM pair (SPEC §5, paper Sec. 3).

    s̃_0 = s_0
    for t = 1 .. T-1:   â_{t-1} = IM(s̃_{t-1}, reduce(ŝ_t));   s̃_t = FM.predict_state(s̃_{t-1}, â_{t-1})
    s̃_T = s_T

The recursion is batched over trajectories and loops over time only. The FM/IM are frozen: no gradient
ever reaches their parameters. With ``stop_gradient=True`` (default) the whole recursion runs without
autograd and the result is a constant target; with ``False`` gradients flow through the IM/FM *inputs*
back into ``ŝ`` (and therefore into the TM), still not into the FM/IM weights.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator
from dataclasses import dataclass

import torch
from torch import nn

from neuroplan.codec import REDUCED_INDEX
from neuroplan.models.tm import logits_to_probs

_REDUCED = torch.as_tensor(REDUCED_INDEX, dtype=torch.long)


@dataclass(frozen=True)
class Rectified:
    """Rectification output; the fixed endpoints are *not* included (they are ``s_0`` and ``s_T``)."""

    states: torch.Tensor  # (B, T-1, 29) s̃_1 .. s̃_{T-1}, mgt a probability
    actions: torch.Tensor  # (B, T-1, 8) â_0 .. â_{T-2}

    def full(self, s0: torch.Tensor, sT: torch.Tensor) -> torch.Tensor:
        """(B, T+1, 29): ``s_0``, the rectified intermediate states, ``s_T``."""
        s0, sT = s0.to(self.states), sT.to(self.states)
        return torch.cat([s0[:, None], self.states, sT[:, None]], dim=1)


@contextlib.contextmanager
def frozen(*modules: nn.Module) -> Iterator[None]:
    """Eval mode and ``requires_grad=False`` on the modules' parameters; restored afterwards."""
    saved = [(m, m.training, [(p, p.requires_grad) for p in m.parameters()]) for m in modules]
    try:
        for m in modules:
            m.eval()
            for p in m.parameters():
                p.requires_grad_(False)
        yield
    finally:
        for m, training, flags in saved:
            m.train(training)
            for p, flag in flags:
                p.requires_grad_(flag)


def rectify(
    pred_raw: torch.Tensor,
    s0: torch.Tensor,
    fm: nn.Module,
    im: nn.Module,
    stop_gradient: bool = True,
) -> Rectified:
    """Rectify ``pred_raw`` (B, T-1, 29; TM output, mgt a logit) starting from ``s0`` (B, 29).

    The IM only sees the *reduced* predicted state (theta and mgt removed), so the mgt conversion does
    not change the result today; it is done anyway so the IM would never see a logit if the reduced
    layout ever changed.
    """
    dtype = next(fm.parameters()).dtype
    pred = logits_to_probs(pred_raw).to(dtype)  # (B, T-1, 29)
    target = pred.detach() if stop_gradient else pred
    reduced = target[..., _REDUCED.to(pred.device)]  # (B, T-1, 21)
    s_prev = s0.to(device=pred.device, dtype=dtype)  # (B, 29)
    states, actions = [], []
    grad_ctx = torch.no_grad() if stop_gradient else contextlib.nullcontext()
    with frozen(fm, im), grad_ctx:
        for t in range(pred.shape[1]):
            a = im(s_prev, reduced[:, t])  # (B, 8)
            s_prev = fm.predict_state(s_prev, a)  # (B, 29)
            actions.append(a)
            states.append(s_prev)
    return Rectified(torch.stack(states, dim=1), torch.stack(actions, dim=1))


__all__ = ["Rectified", "frozen", "rectify"]
