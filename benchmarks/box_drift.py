"""How far a TM moves the box in its own predicted states (a collision term paid by the box).

A TM predicts every slot of its states, the box's pose included; the collision term of TM6-style
variants scores each predicted state against the box that state carries (docs/EXPERIMENTS.md, "The
collision term is partly paid by moving the box"). For each TM, on the obstacle queries of each
family's TM test set, prints the distance between the box centre in each predicted state and the
query's box centre (cm): mean and 95th percentile over queries and states.

Run: ``.venv/bin/python benchmarks/box_drift.py --tm data/tm --tm-test data/tm_test``
(every ``<tm>/<variant>/final/model.pt``, every ``<tm-test>/<family>``), or ``--quick`` (a
random-weight tiny TM on two sampled setups: the mechanics only).
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import numpy as np

from neuroplan.codec import STATE, has_obstacle
from neuroplan.config import SceneConfig, TMConfig, VariantConfig
from neuroplan.data.schema import read_trajectories
from neuroplan.models.tm_inference import load_tm, plan

_OX = STATE["o_xyz"].slice


def drift_cm(model_path: Path, s0: np.ndarray, sT: np.ndarray) -> tuple[float, float]:
    """(mean, p95) cm of the predicted box centres' distance to the queries' (N, 29) box."""
    pred = plan(load_tm(model_path), s0, sT)  # (N, T-1, 29)
    d = np.linalg.norm(pred[..., _OX] - s0[:, None, _OX], axis=-1)  # (N, T-1) m
    return 100 * float(d.mean()), 100 * float(np.percentile(d, 95))


def _quick_inputs(folder: Path) -> tuple[dict[str, Path], dict[str, tuple[np.ndarray, np.ndarray]]]:
    from neuroplan.models.tm_inference import save_tm
    from neuroplan.sim import Scene, sample_setup
    from neuroplan.training.tm import new_tm

    path = folder / "model.pt"
    save_tm(
        path,
        new_tm(TMConfig(n_timesteps=5, d_shared=8), VariantConfig(n_gru=1, d_gru=8)),
        scene=SceneConfig(),
    )
    with Scene(SceneConfig()) as scene:
        setups = [sample_setup(scene, np.random.default_rng([7, i]), with_obstacle=True) for i in range(2)]
        s0 = np.stack([scene.load_setup(s) for s in setups])
        sT = np.stack([scene.goal_state(s) for s in setups])
    return {"random": path}, {"sampled": (s0, sT)}


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--tm", type=Path, default=Path("data/tm"), help="folder of <variant>/final/")
    parser.add_argument("--tm-test", type=Path, default=Path("data/tm_test"), help="folder of <family>/")
    parser.add_argument("--quick", action="store_true", help="a random tiny TM, two sampled setups")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        if args.quick:
            models, families = _quick_inputs(Path(tmp))
        else:
            models = {p.parent.parent.name: p for p in sorted(args.tm.glob("*/final/model.pt"))}
            families = {}
            for folder in sorted(p for p in args.tm_test.iterdir() if p.is_dir()):
                s0, sT = read_trajectories(folder).endpoints()
                keep = has_obstacle(s0)
                families[folder.name] = (s0[keep], sT[keep])
        print("| family | queries | " + " | ".join(models) + " |")
        print("|---|---:|" + "---|" * len(models))
        for family, (s0, sT) in families.items():
            cells = [f"{m:.2f} / {p:.1f}" for m, p in (drift_cm(path, s0, sT) for path in models.values())]
            print(f"| {family} | {len(s0)} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
