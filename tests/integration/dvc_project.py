"""A throw-away copy of the project on the tiny profile, in its own git repository, for real
``dvc repro`` runs (shared by test_pipeline.py and test_faults.py through tests/integration/conftest.py).

The stage scripts import the copied ``neuroplan/`` (PYTHONPATH), which the pipeline files (dvc.yaml,
pipelines/*/dvc.yaml) also list as stage dependencies.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

ROOT = Path(__file__).resolve().parents[2]
BIN = Path(sys.executable).parent
REPRO_TIMEOUT = 3600  # a hang guard (the tiny pipeline's 49 stages took 865 s on 2 busy cores)
MLFLOW_DB = "mlflow.db"  # beside the project folder
# Variants the test project drops from the tiny profile (variants.yaml, ``NAME: null``): each costs
# five stage processes (~1 min of the suite's critical path), and the kept ones run every code path
# the dropped ones do. Kept: TM3 (priors, then rectification), TM4 (supervised, then rectification),
# TM6 (rectification with the collision term), TM5A (supervised, the `anywhere` family). Dropped: TM1
# (TM6 without the collision term: TM3's and TM4's rectification), TM2 (TM1 wider), TM5 (supervised
# only: TM4's first phase, TM5A's regime).
DROPPED = {"TM1": None, "TM2": None, "TM5": None}


@dataclass
class Repro:
    """One ``dvc repro`` (or any command): exit status, combined output, wall time."""

    returncode: int
    output: str
    seconds: float

    @property
    def ran(self) -> list[str]:
        return [stage_name(m) for m in re.findall(r"Running stage '([^']+)'", self.output)]


def stage_name(dvc_name: str) -> str:
    """``pipelines/tm_rectify/dvc.yaml:tm_rectify@TM3`` -> ``tm_rectify@TM3``: a stage's name without
    the file DVC names it by when it is not in ./dvc.yaml."""
    return dvc_name.rsplit(":", 1)[-1]


@dataclass
class TinyProject:
    dir: Path
    env: dict[str, str]
    tracking_uri: str
    first: Repro  # the first `dvc repro` (of ``targets``)
    targets: tuple[str, ...] = ()  # the stages this project runs (and their upstream); () = all
    followups: Any = None  # a Future of test_pipeline.py's follow-up repros (tests/integration/conftest.py)

    def run(self, *args: str, timeout: float = 600, **env: str) -> subprocess.CompletedProcess:
        return subprocess.run(
            list(args), cwd=self.dir, env={**self.env, **env}, capture_output=True, text=True, timeout=timeout
        )

    def timed(self, *args: str, timeout: float = REPRO_TIMEOUT, **env: str) -> Repro:
        """Run a command with stdout and stderr interleaved, timed."""
        start = time.perf_counter()
        out = subprocess.run(
            list(args),
            cwd=self.dir,
            env={**self.env, **env},
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
            timeout=timeout,
        )
        return Repro(out.returncode, out.stdout, time.perf_counter() - start)

    def dvc(self, *args: str, **env: str) -> Repro:
        return self.timed(str(BIN / "dvc"), *args, **env)

    def status(self) -> str:
        """``dvc status`` of the project's stages ("Data and pipelines are up to date." when none is
        stale)."""
        scope = ("--with-deps", *self.targets) if self.targets else ()
        return self.run(str(BIN / "dvc"), "status", *scope).stdout

    def stale(self) -> set[str]:
        """Names of the stages ``dvc status`` finds stale (:func:`stage_name`)."""
        out = self.run(str(BIN / "dvc"), "status", "--json")
        return {stage_name(n) for n in json.loads(out.stdout)}

    def repro(self, *args: str, **env: str) -> Repro:
        """``dvc repro`` of the project's stages (all of them unless ``targets`` names some)."""
        return self.dvc("repro", *args, *self.targets, **env)


def copy_project(dst: Path) -> None:
    for name in ("dvc.yaml", "params.yaml", ".dvcignore", "variants.yaml"):
        shutil.copy2(ROOT / name, dst / name)
    # With the bytecode and the compiled kernels (`make test` compiles the package first): Python
    # and numba check them against each source's size and mtime, which copytree keeps, so no stage
    # process compiles the package again (~0.4 s each; the kernels ~7 s once).
    for name in ("profiles", "stages", "neuroplan"):
        shutil.copytree(ROOT / name, dst / name)
    # The pipeline files without their locks, as dvc.yaml without dvc.lock: the tiny project's
    # locks are its own (the committed ones are the default profile's).
    shutil.copytree(ROOT / "pipelines", dst / "pipelines", ignore=shutil.ignore_patterns("dvc.lock"))
    shutil.copytree(ROOT / "reports" / "reference", dst / "reports" / "reference")
    (dst / ".dvc").mkdir()
    shutil.copy2(ROOT / ".dvc" / "config", dst / ".dvc" / "config")
    (dst / ".gitignore").write_text("mlruns/\nmlartifacts/\n*.db\n")


def git(cwd: Path, *args: str) -> None:
    ident = ["-c", "user.name=neuroplan-test", "-c", "user.email=test@example.invalid"]
    subprocess.run(
        ["git", *ident, "-c", "commit.gpgsign=false", *args],
        cwd=cwd,
        check=True,
        capture_output=True,
        timeout=60,
    )


def _env(root: Path, proj: Path) -> dict[str, str]:
    """Environment of the project ``proj``, its MLflow store and DVC site cache under ``root``."""
    env = {
        **os.environ,
        "PATH": f"{BIN}{os.pathsep}{os.environ.get('PATH', '')}",  # `python` in dvc.yaml = this venv
        "MLFLOW_TRACKING_URI": f"sqlite:///{root / MLFLOW_DB}",
        # The copy's package, not the editable install: the copy is frozen, so code edited in the
        # working tree meanwhile cannot change generated bytes (code_hash) between two repros.
        "PYTHONPATH": str(proj),
        "PYTHONDONTWRITEBYTECODE": "1",
        "DVC_NO_ANALYTICS": "1",
        "DVC_SITE_CACHE_DIR": str(root / "dvc-site-cache"),
    }
    env.pop("VIRTUAL_ENV", None)
    return env


def make_tiny_project(root: Path, targets: tuple[str, ...] = ()) -> TinyProject:
    """Copy the project under ``root``, switch it to the tiny profile, commit, run ``dvc repro``
    (of ``targets`` and the stages above them; all stages when empty)."""
    proj = root / "project"
    proj.mkdir()
    copy_project(proj)
    (proj / "variants.yaml").write_text(yaml.safe_dump(DROPPED))
    env = _env(root, proj)
    out = subprocess.run(
        [str(BIN / "neuroplan"), "profile", "tiny"],
        cwd=proj,
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )
    if out.returncode != 0:
        raise RuntimeError(f"neuroplan profile tiny failed: {out.stderr}")
    git(proj, "init", "-q")
    git(proj, "add", "-A")
    git(proj, "commit", "-q", "-m", "tiny project")
    p = TinyProject(proj, env, env["MLFLOW_TRACKING_URI"], Repro(0, "", 0.0), targets)
    p.first = p.repro()
    return p


def clone_project(p: TinyProject, root: Path) -> TinyProject:
    """An independent copy of the finished project ``p`` under ``root``: its git repository, DVC cache
    and outputs, and its MLflow store (copytree keeps mtimes; DVC re-hashes the moved files)."""
    proj = root / "project"
    shutil.copytree(p.dir, proj, symlinks=True)
    shutil.copy2(p.dir.parent / MLFLOW_DB, root / MLFLOW_DB)
    env = _env(root, proj)
    return TinyProject(proj, env, env["MLFLOW_TRACKING_URI"], p.first)


@dataclass
class Followups(TinyProject):
    """The clone of the finished project, with what test_pipeline.py checks after the first repro
    (:func:`run_followups`)."""

    second: Repro | None = None  # a second `dvc repro`: must run nothing
    status_after_second: str = ""
    tm7: Repro | None = None  # `dvc repro` after adding a TM7 variant to variants.yaml only


def run_followups(c: TinyProject) -> Followups:
    """A second repro, ``dvc status``, then TM7 (TM6 with a wider GRU, in variants.yaml) and a repro,
    in the clone ``c`` (:func:`clone_project`, made before anything else touches the original): the
    fault tests can meanwhile use the original on the other core."""
    second = c.dvc("repro")
    status = c.status()
    tm6 = yaml.safe_load((c.dir / "params.yaml").read_text())["variants"]["TM6"]
    # The one place a user adds a variant; `neuroplan profile` merges it into params.yaml.
    tm7 = {"TM7": {**tm6, "d_gru": tm6["d_gru"] + 8}}
    (c.dir / "variants.yaml").write_text(yaml.safe_dump({**DROPPED, **tm7}))
    profile = c.run(str(BIN / "neuroplan"), "profile", "tiny")
    if profile.returncode != 0:
        raise RuntimeError(f"neuroplan profile tiny failed: {profile.stderr}")
    tm7 = c.dvc("repro")
    done = {"second": second, "status_after_second": status, "tm7": tm7}
    return Followups(c.dir, c.env, c.tracking_uri, c.first, **done)
