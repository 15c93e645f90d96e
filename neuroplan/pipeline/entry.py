"""Shared argument handling for ``stages/*.py``: ``--params`` plus named paths, then one call."""

from __future__ import annotations

import argparse
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

from neuroplan.config import Params, load_params, params_hash
from neuroplan.executor import EXECUTORS
from neuroplan.pipeline.context import StageContext, exit_on_user_error

EXECUTOR_ENV = "NEUROPLAN_EXECUTOR"


def stage_main(
    doc: str,
    paths: list[str],
    sections: list[str],
    call: Callable[[Params, argparse.Namespace, StageContext], Any],
    environ: Mapping[str, str],
    extra: Callable[[argparse.ArgumentParser], None] | None = None,
    tracked: Callable[[Params, argparse.Namespace], bool] | None = None,
) -> None:
    """Parse ``--params`` and ``--<path>`` options, load params, build the context, run ``call``.

    ``tracked(params, args)`` False: this call logs nothing, so the tracking store is not checked
    (e.g. a training phase with no epochs, which copies its input; default: always checked).

    ``environ`` (the stage script's ``os.environ``) supplies ``MLFLOW_TRACKING_URI``,
    ``NEUROPLAN_EXECUTOR`` (``--executor``'s default; how ``neuroplan repro --executor`` reaches
    the stages through DVC) and ``RAY_ADDRESS``.
    """
    parser = argparse.ArgumentParser(description=doc)
    parser.add_argument("--params", type=Path, default=Path("params.yaml"))
    for name in paths:
        parser.add_argument(f"--{name.replace('_', '-')}", dest=name, type=Path, required=True)
    parser.add_argument(
        "--device", default=None, help="torch device for training (default: CUDA if available, else CPU)"
    )
    parser.add_argument(
        "--executor",
        choices=EXECUTORS,
        default=environ.get(EXECUTOR_ENV) or "local",
        help=f"where shards and simulator episodes run (default: ${EXECUTOR_ENV} or local)",
    )
    if extra:
        extra(parser)
    args = parser.parse_args()

    def run() -> None:
        params = load_params(args.params)
        variant = getattr(args, "variant", None)
        # Section names may name an argument, e.g. "{kind}" -> the fm or im section.
        picked = [getattr(params, s.format(**vars(args))) for s in sections]
        if variant is not None:
            from neuroplan.errors import ConfigError

            if variant not in params.variants:
                raise ConfigError(
                    f"variants.{variant}: no such variant; defined: {', '.join(params.variants)}"
                )
            picked.append(params.variants[variant])
        ctx = StageContext(
            tracking=params.tracking,
            tracking_uri=environ.get("MLFLOW_TRACKING_URI"),
            project_dir=Path.cwd(),
            params_hash=params_hash(*picked),
            workers=params.data.workers,
            device=args.device,
            executor=args.executor,
            ray_address=environ.get("RAY_ADDRESS"),
        )
        if tracked is None or tracked(params, args):
            ctx.preflight()  # an unusable tracking store fails here, in seconds, before any work
        call(params, args, ctx)

    exit_on_user_error(run)


def family_option(parser: argparse.ArgumentParser) -> None:
    """``--family NAME``: the scene family (``scene.obstacle_placement``) whose data a stage makes."""
    from neuroplan.config import OBSTACLE_PLACEMENTS

    parser.add_argument("--family", choices=OBSTACLE_PLACEMENTS, required=True)


def runtime_option(parser: argparse.ArgumentParser) -> None:
    """``--runtime PATH``: where a stage writes its run-time figures (seconds, rates, git commit).

    Kept out of meta.json and the metrics files, which identical work must reproduce byte for byte.
    """
    parser.add_argument("--runtime", type=Path, default=None, help="JSON file for run-time figures")
