"""What every stage function receives besides its configs: tracking settings and the project root."""

from __future__ import annotations

import sys
from collections.abc import Callable
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

from neuroplan.config import TrackingConfig
from neuroplan.errors import NeuroplanError
from neuroplan.executor import Executor

# Every TM phase logs under this stage tag, with a "phase" tag, nested under its variant's run.
TM_TRAIN_STAGE = "train_tm"


@dataclass(frozen=True)
class StageContext:
    """Run-wide settings a stage needs; built by the stage script or the CLI, never from globals."""

    tracking: TrackingConfig
    tracking_uri: str | None  # MLFLOW_TRACKING_URI, read by the caller
    project_dir: Path
    params_hash: str
    workers: int = 0
    show_progress: bool = True
    device: str | None = None  # torch device for training ("cpu", "cuda", ...); None: CUDA if available
    executor: str = "local"  # where shards and episode batches run (neuroplan.executor.EXECUTORS)
    ray_address: str | None = None  # RAY_ADDRESS, read by the caller; None: a local Ray instance

    @cached_property
    def pool(self) -> Executor:
        """The executor, made on first use (starting Ray takes seconds; most stages never need it)."""
        from neuroplan.executor import make_executor

        return make_executor(self.executor, self.workers, self.ray_address)

    def run(self, stage: str, variant: str | None = None):
        """An MLflow run for this stage execution (no-op when tracking is disabled)."""
        from neuroplan.artifacts import git_commit
        from neuroplan.tracking import start_run

        return start_run(
            self.tracking,
            stage=stage,
            variant=variant,
            params_hash=self.params_hash,
            git_commit=git_commit(self.project_dir),
            tracking_uri=self.tracking_uri,
            project_dir=self.project_dir,
        )

    def preflight(self) -> None:
        """Check the tracking store, and a Ray cluster's address, before any work (seconds; one-line
        error naming the fix).

        DVC has already removed the stage's outputs when the command starts, so failing fast here
        loses no computed result; the cached outputs come back with ``dvc checkout``.
        """
        from neuroplan.executor import check_ray_address
        from neuroplan.tracking import check_store

        check_store(self.tracking, self.tracking_uri, self.project_dir)
        if self.executor == "ray" and self.ray_address:
            check_ray_address(self.ray_address)

    def phase_run(self, stage: str, variant: str, phase: str, init_checkpoint: Path | None):
        """The run of one training phase, nested under the variant run that produced
        ``init_checkpoint`` (or a new one); call ``run.record_model(checkpoint)`` once it is written."""
        from neuroplan.artifacts import file_sha256, git_commit
        from neuroplan.tracking import start_phase_run

        # A missing start checkpoint is the training's error to report, not the hash's.
        use = self.tracking.enabled and init_checkpoint is not None and Path(init_checkpoint).is_file()
        return start_phase_run(
            self.tracking,
            stage,
            variant,
            phase,
            file_sha256(init_checkpoint) if use else None,
            self.params_hash,
            git_commit(self.project_dir),
            self.tracking_uri,
            self.project_dir,
        )

    def model_run(self, stage: str, variant: str, checkpoint: Path, detail: bool = True):
        """``(variant run, detail run)`` of the run that produced ``checkpoint`` (found by its SHA-256),
        so ``mlflow ui`` compares the variants' models side by side (neuroplan.tracking.log_to_model_run)."""
        from neuroplan.artifacts import file_sha256, git_commit
        from neuroplan.tracking import log_to_model_run

        return log_to_model_run(
            self.tracking,
            stage,
            variant,
            file_sha256(checkpoint) if self.tracking.enabled else "",
            self.params_hash,
            git_commit(self.project_dir),
            self.tracking_uri,
            self.project_dir,
            detail,
        )


def exit_on_user_error(fn: Callable[[], object]) -> None:
    """Run ``fn``; a :class:`NeuroplanError` or a full/read-only disk becomes one line on stderr
    and exit status 1."""
    from neuroplan.artifacts import disk_error, disk_message

    try:
        fn()
    except NeuroplanError as exc:
        print(f"error: {exc}", file=sys.stderr)
        raise SystemExit(1) from None
    except OSError as exc:
        if not disk_error(exc):
            raise
        print(f"error: {disk_message(exc)}", file=sys.stderr)
        raise SystemExit(1) from None
    except KeyboardInterrupt:
        print("interrupted: finished shards/checkpoints are kept; rerun to resume", file=sys.stderr)
        raise SystemExit(130) from None
