"""Train the contact head (:mod:`neuroplan.models.contact`) on configurations the robot generates itself.

Data (self-supervised: no expert trajectory, only D3's *queries* -- the start and goal the TM is
trained on -- and the simulator's distance query):

- per obstacle query, ``per_query`` configurations on paths between its start and goal: half on the
  straight joint-space line, half on lines bent by ``sin(πu) b`` with ``b ~ N(0, BEND²)`` per
  joint (clipped to the joint limits). These are the paths a TM proposes, and they pass through,
  beside and around the box, so contacts and near-misses (hard negatives, a few cm from the box)
  both come in numbers;
- each configuration ``θ'`` is split into a start ``θ' − δ`` and a command ``δ ~ U(±dq_max)``, the
  (s, a) form the head is asked in;
- label: PyBullet's robot-box distance of ``θ'`` at most ``margin`` (:func:`label_contacts`; the
  collision spheres settle most rows, the exact query the rest).

Validation (and the calibration the diagnosis reports) holds out whole queries.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as nnf
from torch import Tensor, nn

from neuroplan.codec import ACTION_DIM, STATE, THETA_LOWER, THETA_UPPER, has_obstacle
from neuroplan.config import ContactConfig, SceneConfig, to_dict
from neuroplan.errors import TrainingError
from neuroplan.models.checkpoint import save_checkpoint
from neuroplan.models.contact import ContactHead
from neuroplan.sim.scene import Scene, Setup
from neuroplan.training.fm_im import split_by_setup
from neuroplan.training.loop import fit

BEND = 0.35  # rad: spread of a bent path's mid-point offset per joint
RELIABILITY_BINS = 10
_TH = STATE["theta"].slice


def contact_configurations(
    s0: np.ndarray, sT: np.ndarray, per_query: int, dq_max: float, seed: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(s (M, 29), a (M, 8), query (M,))`` from the obstacle queries among ``s0``/``sT`` (N, 29)."""
    rng = np.random.default_rng(np.random.SeedSequence(seed))
    idx = np.flatnonzero(has_obstacle(s0))
    n = len(idx) * per_query
    q = np.repeat(idx, per_query)  # (M,)
    u = rng.uniform(0.0, 1.0, n)[:, None]
    bent = (np.arange(n) % per_query >= per_query // 2)[:, None]
    b = rng.normal(0.0, BEND, (n, 7)) * bent
    theta = (1 - u) * s0[q, _TH] + u * sT[q, _TH] + np.sin(np.pi * u) * b
    theta = np.clip(theta, THETA_LOWER, THETA_UPPER)  # (M, 7) the commanded next configurations
    delta = rng.uniform(-dq_max, dq_max, (n, 7))
    s = s0[q].copy()
    s[:, _TH] = theta - delta
    a = np.zeros((n, ACTION_DIM))
    a[:, :7] = delta
    return s, a, q


def placed_box_groups(scene: Scene, s: np.ndarray, a: np.ndarray) -> Iterator[tuple[np.ndarray, np.ndarray]]:
    """Rows of ``s`` (M, 29) grouped by box pose, with their configurations ``θ + clip(Δθ, ±dq_max)``:
    yields ``(rows, theta)`` ((k,) indices, (k, 7)) with ``scene`` holding that box (one placement
    per pose, the expensive part); rows without an obstacle are skipped."""
    dq = scene.cfg.dq_max
    theta = s[:, _TH] + np.clip(a[:, :7], -dq, dq)  # (M, 7)
    box = s[:, STATE["o_xyz"].start : STATE["o_R"].slice.stop]  # (M, 7)
    keys, inverse = np.unique(box, axis=0, return_inverse=True)
    for k in range(len(keys)):
        rows = np.flatnonzero(inverse.reshape(-1) == k)
        if has_obstacle(s[rows[0]]):
            scene.place_setup(Setup.from_state(s[rows[0]], theta[rows[0]]))
            yield rows, theta[rows]


def label_contacts(scene: Scene, s: np.ndarray, a: np.ndarray, margin: float) -> np.ndarray:
    """(M,) bool: the robot at ``θ + clip(Δθ, ±dq_max)`` comes within ``margin`` (m) of the state's box.

    The spheres' sure verdicts first, PyBullet's exact distance where they cannot tell (one
    placement per box pose, :func:`placed_box_groups`). Rows without an obstacle are False.
    """
    out = np.zeros(len(s), dtype=bool)
    for rows, theta in placed_box_groups(scene, s, a):
        verdict = scene.obstacle_verdicts(theta, margin)  # +1 far, -1 within, 0 unknown
        hit = verdict < 0
        for j in np.flatnonzero(verdict == 0):
            hit[j] = scene.obstacle_distance(theta[j]) <= margin
        out[rows] = hit
    return out


def reliability(p: np.ndarray, y: np.ndarray, bins: int = RELIABILITY_BINS) -> list[dict[str, float]]:
    """Reliability curve: per equal-width bin of predicted ``p`` (N,), its count, mean p and the
    observed rate of ``y`` (N,) (NaN in an empty bin)."""
    edges = np.linspace(0.0, 1.0, bins + 1)
    which = np.clip(np.digitize(p, edges[1:-1]), 0, bins - 1)
    out = []
    for b in range(bins):
        m = which == b
        n = int(m.sum())
        out.append(
            {
                "lo": float(edges[b]),
                "hi": float(edges[b + 1]),
                "n": n,
                "mean_p": float(p[m].mean()) if n else float("nan"),
                "rate": float(np.mean(y[m])) if n else float("nan"),
            }
        )
    return out


def _loss(pos_weight: float):
    def loss_fn(m: nn.Module, batch: tuple[Tensor, ...]) -> tuple[Tensor, dict[str, Tensor]]:
        bs, ba, by = batch
        bce = nnf.binary_cross_entropy_with_logits(
            m.collision_logit(bs, ba), by, pos_weight=torch.tensor(pos_weight, device=by.device)
        )
        return bce, {"bce": bce.detach()}

    return loss_fn


def train_contact_head(
    s: np.ndarray,
    a: np.ndarray,
    y: np.ndarray,
    query: np.ndarray,
    cfg: ContactConfig,
    scene_cfg: SceneConfig,
    out_path: str | Path | None = None,
    device: torch.device | str | None = None,
    progress: bool = True,
) -> tuple[ContactHead, dict]:
    """Fit a :class:`ContactHead` to labels ``y`` (M,) of ``(s, a)``; whole queries are validation.

    Unweighted BCE (``pos_weight`` 1): the head's probability is meant to be calibrated, so the
    diagnosis can read it as a rate. Returns the head (best validation weights) and a summary with
    the validation reliability curve.
    """
    if len(s) == 0:
        raise TrainingError("contact head: no obstacle queries to generate configurations from")
    tr, va = split_by_setup(np.asarray(query), cfg.train.val_fraction, cfg.train.seed)
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(cfg.train.seed)
        head = ContactHead(cfg, scene_cfg)
    head.fit_normalization(s[tr], a[tr])
    yf = np.asarray(y, dtype=np.float64)
    res = fit(
        head, _loss(1.0), (s[tr], a[tr], yf[tr]), (s[va], a[va], yf[va]), cfg.train,
        device=device, progress=progress, name="contact",
    )  # fmt: skip
    head = head.cpu().eval()
    with torch.no_grad():
        p = torch.sigmoid(
            head.collision_logit(torch.as_tensor(s[va]).float(), torch.as_tensor(a[va]).float())
        )
    summary = {
        "n_train": len(tr),
        "n_val": len(va),
        "contact_rate": float(yf.mean()),
        "best_val_loss": res.best_val_loss,
        "best_epoch": res.best_epoch,
        "reliability_val": reliability(p.double().numpy(), yf[va]),
    }
    if out_path is not None:
        model_cfg = {"contact": to_dict(cfg), "scene": to_dict(scene_cfg)}
        save_checkpoint(out_path, head, "contact", model_cfg, {"best_epoch": res.best_epoch})
    return head, summary


__all__ = ["BEND", "contact_configurations", "label_contacts", "reliability", "train_contact_head"]
