"""MLflow experiment tracking: one run per stage execution (SPEC §8).

This is the only module that imports mlflow, and it does so lazily inside functions, so importing
``neuroplan.tracking`` costs nothing and the library works with tracking disabled even where the
store cannot be reached.

Store selection: the caller passes ``tracking_uri`` (the CLI/stage layer reads
``MLFLOW_TRACKING_URI`` from the environment; the library never does). ``None`` means the embedded
MLflow 3 default, ``sqlite:///<project_dir>/mlflow.db`` with artifacts in ``<project_dir>/mlartifacts``,
so ``mlflow ui`` started in ``project_dir`` shows every run.

Failure policy: a store that cannot be opened is a one-line :class:`NeuroplanError` (the user can fix
the URI or set ``tracking.enabled: false``). :func:`check_store` finds that out before a stage does
any work, within seconds: MLflow's own HTTP client retries a dead server for minutes. A failure
*while* logging is a warning only, because the DVC outputs are the authoritative results and MLflow
is a mirror of them; losing a training stage to a locked sqlite file would be the worse outcome.
Stages therefore write their outputs before they open a run after the work.
"""

from __future__ import annotations

import contextlib
import dataclasses
import functools
import json
import logging
import math
import os
import re
import socket
import tempfile
import time
import urllib.error
import urllib.parse
import urllib.request
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Any

from neuroplan.artifacts import file_sha256, git_commit
from neuroplan.config import TrackingConfig, to_dict
from neuroplan.errors import NeuroplanError

log = logging.getLogger(__name__)

# MLflow's own limits (mlflow.utils.validation); kept here so that nothing is rejected server-side.
MAX_KEY_LENGTH = 250
MAX_PARAM_LENGTH = 6000
MAX_TAG_LENGTH = 8000
_PARAMS_PER_BATCH = 100
_METRICS_PER_BATCH = 1000

TAG_KEYS = ("stage", "variant", "git_commit", "params_hash")

# How runs hang together (docs/TRACKING.md): one run per trained model of a variant, its training
# phases and evaluations as child runs, all found by the checkpoint's SHA-256, never by recency.
KIND_TAG = "run_kind"
VARIANT_RUN, PHASE_RUN, EVALUATION_RUN = "variant", "phase", "evaluation"
MODEL_TAG = "model_sha256"  # the checkpoint a run wrote (phase, variant) or evaluated (evaluation)
INIT_TAG = "init_sha256"  # the checkpoint a phase started from
PARENT_TAG = "mlflow.parentRunId"  # MLflow's own: nests a run under its parent in the UI
# MLflow 3's UI opens an experiment in its GenAI view unless this tag says otherwise.
EXPERIMENT_KIND_TAG = "mlflow.experimentKind"
EXPERIMENT_TAGS = {EXPERIMENT_KIND_TAG: "custom_model_development"}


def default_tracking_uri(project_dir: Path) -> str:
    """The embedded sqlite store of ``project_dir`` (what MLflow 3 uses by default in that folder)."""
    return "sqlite:///" + str(Path(project_dir).resolve() / "mlflow.db")


def flatten_params(params: Mapping[str, Any], prefix: str = "") -> dict[str, str]:
    """Flatten nested mappings/dataclasses to ``{"a.b.c": "value"}``; long values are truncated.

    Lists and tuples become JSON so that ``[0.45, 0.75]`` reads naturally in the UI.
    """
    out: dict[str, str] = {}
    for key, value in params.items():
        name = f"{prefix}{key}"
        if dataclasses.is_dataclass(value) and not isinstance(value, type):
            value = to_dict(value)
        if isinstance(value, Mapping):
            if value:
                out.update(flatten_params(value, prefix=f"{name}."))
            else:
                out[name] = "{}"
            continue
        text = json.dumps(to_dict(value), default=str) if isinstance(value, (list, tuple)) else str(value)
        out[_key(name)] = _clip(text, MAX_PARAM_LENGTH)
    return out


def _clip(text: str, limit: int) -> str:
    return text if len(text) <= limit else text[: limit - 3] + "..."


# What MLflow accepts in a param, metric or tag name; a batch with any other character is rejected
# whole (e.g. the unscreened row "TM1+hybrid"), so such characters become "_".
_NOT_IN_KEY = re.compile(r"[^A-Za-z0-9_\-. /:]")


def _key(name: object) -> str:
    """``name`` as an MLflow key: characters MLflow rejects replaced by "_", clipped to its length."""
    return _clip(_NOT_IN_KEY.sub("_", str(name)), MAX_KEY_LENGTH)


class Run:
    """Handle on one MLflow run; every method is safe to call when tracking is disabled.

    Methods match the training loops' ``on_metrics(metrics, step)`` callback, so
    ``run.log_metrics`` can be passed directly.
    """

    def __init__(self, client: Any = None, run_id: str | None = None) -> None:
        self._client = client
        self.run_id = run_id
        self.parent: Run | None = None  # a phase run's variant run (start_phase_run)
        self._warned = False
        self._gone = False  # set once the store stopped answering (see _safe)

    @property
    def enabled(self) -> bool:
        """False for the no-op run returned when tracking is disabled."""
        return self._client is not None

    def log_params(self, params: Mapping[str, Any]) -> None:
        """Log (nested) params once per run; MLflow params are immutable, so re-logging a key with a
        different value fails and is reported as a warning."""
        if not self.enabled or not params:
            return
        from mlflow.entities import Param

        items = [Param(k, v) for k, v in flatten_params(params).items()]
        for i in range(0, len(items), _PARAMS_PER_BATCH):
            self._safe(
                "log_params", self._client.log_batch, self.run_id, params=items[i : i + _PARAMS_PER_BATCH]
            )

    def log_metrics(self, metrics: Mapping[str, float], step: int | None = None) -> None:
        """Log scalar metrics in one batch; NaN/inf are skipped (MLflow stores inf as 1.8e308, which
        would read as a real number in the UI)."""
        if not self.enabled or not metrics:
            return
        from mlflow.entities import Metric

        now = int(time.time() * 1000)
        items = []
        skipped = []
        for key, value in metrics.items():
            try:
                v = float(value)
            except (TypeError, ValueError):
                skipped.append(key)
                continue
            if not math.isfinite(v):
                skipped.append(key)
                continue
            items.append(Metric(_key(key), v, now, int(step or 0)))
        if skipped:
            log.debug("tracking: skipped non-finite metrics %s", ", ".join(map(str, skipped)))
        for i in range(0, len(items), _METRICS_PER_BATCH):
            self._safe(
                "log_metrics", self._client.log_batch, self.run_id, metrics=items[i : i + _METRICS_PER_BATCH]
            )

    def set_tags(self, tags: Mapping[str, Any]) -> None:
        """Set string tags; ``None`` values are left out."""
        if not self.enabled or not tags:
            return
        from mlflow.entities import RunTag

        items = [RunTag(_key(k), _clip(str(v), MAX_TAG_LENGTH)) for k, v in tags.items() if v is not None]
        for i in range(0, len(items), _PARAMS_PER_BATCH):
            self._safe("set_tags", self._client.log_batch, self.run_id, tags=items[i : i + _PARAMS_PER_BATCH])

    def record_model(self, checkpoint: Path) -> None:
        """Tag this run, and its variant run, with the SHA-256 of the checkpoint it wrote.

        The variant run's tag moves on with each phase, so it always names the newest checkpoint of
        its chain: the one the next phase starts from and the evaluation stages look up.
        """
        if not self.enabled:
            return
        tag = {MODEL_TAG: file_sha256(checkpoint)}
        self.set_tags(tag)
        if self.parent is not None:
            self.parent.set_tags(tag)

    def log_artifact(self, path: Path, artifact_path: str | None = None) -> None:
        """Copy a file (or a whole folder) into the run's artifacts; a missing path is a warning."""
        if not self.enabled:
            return
        path = Path(path)
        if not path.exists():
            self._warn(f"artifact {path} does not exist; not logged")
            return
        fn = self._client.log_artifacts if path.is_dir() else self._client.log_artifact
        self._safe("log_artifact", fn, self.run_id, str(path), artifact_path)

    # A failed call that took this long was MLflow's client retrying a store that went away during
    # the stage (minutes per call): further calls to this run are skipped instead of repeating that.
    give_up_after_s = 5.0

    def _safe(self, what: str, fn: Any, *args: Any, **kwargs: Any) -> None:
        if self._gone:
            return
        start = time.perf_counter()
        try:
            fn(*args, **kwargs)
        except Exception as exc:  # a logging failure must not cost a finished stage its result
            self._warn(
                f"{what} failed ({type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''})"
            )
            if time.perf_counter() - start >= self.give_up_after_s:
                self._gone = True
                log.warning("MLflow run %s: store unreachable; no further logging to it", self.run_id)

    def _warn(self, msg: str) -> None:
        # One warning per run is enough to notice; repeating it every epoch would bury the progress bar.
        level = logging.DEBUG if self._warned else logging.WARNING
        log.log(level, "MLflow run %s: %s", self.run_id, msg)
        self._warned = True


def _quiet_mlflow() -> None:
    """Silence MLflow's INFO chatter (database creation/migration); warnings and errors still show."""
    for name in ("mlflow.store.db.utils", "alembic", "alembic.runtime.migration", "mlflow.tracking"):
        logging.getLogger(name).setLevel(logging.WARNING)


@functools.lru_cache(maxsize=8)
def _client(uri: str) -> Any:
    # Cached: opening a sqlite store checks its schema migrations, which costs ~1 s per open.
    _quiet_mlflow()
    from mlflow.tracking import MlflowClient

    client = MlflowClient(tracking_uri=uri)
    client.search_experiments(max_results=1)  # fail here, with one clear message, if unreachable
    return client


def _open(cfg: TrackingConfig, tracking_uri: str | None, project_dir: Path) -> tuple[Any, str]:
    """Client and experiment id; the experiment is created on first use."""
    uri = tracking_uri or default_tracking_uri(project_dir)
    try:
        client = _client(uri)
        exp = client.get_experiment_by_name(cfg.experiment)
        if exp is not None:
            _mark_experiment_kind(client, exp)
            return client, exp.experiment_id
        location = None if tracking_uri else (Path(project_dir).resolve() / "mlartifacts").as_uri()
        try:
            return client, client.create_experiment(
                cfg.experiment, artifact_location=location, tags=EXPERIMENT_TAGS
            )
        except Exception:
            # Another stage may have created it in the meantime (parallel `dvc exp run`).
            exp = client.get_experiment_by_name(cfg.experiment)
            if exp is None:
                raise
            return client, exp.experiment_id
    except Exception as exc:
        _client.cache_clear()
        first = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise NeuroplanError(
            f"MLflow store {uri} cannot be used ({first}); "
            "fix MLFLOW_TRACKING_URI or set tracking.enabled: false"
        ) from None


PREFLIGHT_TIMEOUT_S = 3.0  # per HTTP attempt; a live MLflow server answers in milliseconds
PREFLIGHT_TRIES = 2  # bounded: two attempts with a short pause cover a server that is just restarting


def check_store(
    cfg: TrackingConfig,
    tracking_uri: str | None,
    project_dir: Path,
    timeout_s: float = PREFLIGHT_TIMEOUT_S,
    tries: int = PREFLIGHT_TRIES,
) -> None:
    """Fail fast, with one line naming the fix, when the tracking store cannot be used.

    Called before a stage does any work, so that an unreachable server costs seconds rather than
    MLflow's minutes of retries, and fails the stage before it has computed anything. An HTTP(S)
    server is probed directly with a short timeout; any HTTP answer below 500 means it is there (the
    MLflow client, with its credentials, does the rest). A sqlite store's folder must be writable
    (sqlite writes a journal beside the database; MLflow retries a read-only one for minutes). Then
    the store is opened.
    """
    if not cfg.enabled:
        return
    uri = tracking_uri or default_tracking_uri(project_dir)
    if urllib.parse.urlparse(uri).scheme in ("http", "https"):
        _probe_http(uri, cfg.experiment, timeout_s, tries)
    if uri.startswith(SQLITE_PREFIX):
        _check_sqlite(uri)
    _open(cfg, tracking_uri, project_dir)


SQLITE_PREFIX = "sqlite:///"  # then the database path: absolute with a fourth slash, else relative


def _check_sqlite(uri: str) -> None:
    """One line when the sqlite database, or the folder it is (to be) created in, cannot be written.

    Tried, not looked up in the permission bits: a read-only mount, a full disk or root on a 0500
    folder each answer differently to ``os.access``.
    """
    db = Path(uri[len(SQLITE_PREFIX) :].split("?", 1)[0])
    if not str(db) or str(db) == ":memory:" or not db.parent.is_dir():
        return  # nothing to probe: MLflow's own error is short for these
    target = db
    try:
        if db.exists():
            with open(db, "ab"):  # opened for writing, nothing written
                pass
        target = db.parent
        with tempfile.TemporaryFile(dir=db.parent):  # sqlite's journal goes beside the database
            pass
    except OSError as exc:
        raise NeuroplanError(
            f"MLflow store {uri}: cannot write {target} ({exc.strerror or type(exc).__name__}); "
            "fix MLFLOW_TRACKING_URI or set tracking.enabled: false"
        ) from None


def _probe_http(uri: str, experiment: str, timeout_s: float, tries: int) -> None:
    query = urllib.parse.urlencode({"experiment_name": experiment})
    url = f"{uri.rstrip('/')}/api/2.0/mlflow/experiments/get-by-name?{query}"
    problem = "no answer"
    for attempt in range(max(tries, 1)):
        if attempt:
            time.sleep(0.5)
        try:
            with urllib.request.urlopen(url, timeout=timeout_s):
                return
        except urllib.error.HTTPError as exc:
            if exc.code < 500:
                return  # the server answered (unknown experiment, auth needed, ...): it is reachable
            problem = f"HTTP {exc.code}"
        except (urllib.error.URLError, OSError) as exc:
            reason = getattr(exc, "reason", exc)
            problem = str(reason).splitlines()[0] if str(reason) else type(exc).__name__
    raise NeuroplanError(
        f"MLflow server {uri} unreachable ({problem}; {tries} tries, {timeout_s:g} s timeout); "
        "start it, fix MLFLOW_TRACKING_URI, or set tracking.enabled: false"
    )


def _base_tags(
    stage: str, variant: str | None, params_hash: str, commit: str | None
) -> dict[str, str | None]:
    name = f"{stage}:{variant}" if variant else stage
    return {
        "stage": stage,
        "variant": variant,
        "git_commit": commit,
        "params_hash": params_hash,
        "mlflow.runName": name,
        "mlflow.source.git.commit": commit,  # shown in the UI's source column
    }


# Who runs a run: a run left RUNNING by a process that is gone (SIGKILL, power loss) is ended KILLED
# by the next start of its stage on the same host (:func:`_end_orphans`).
PID_TAG = "neuroplan.pid"
HOST_TAG = "neuroplan.host"


def _process_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True  # someone else's process
    return True


def _end_orphans(client: Any, experiment_id: str, stage: str) -> list[str]:
    """Mark KILLED the ``stage`` runs still RUNNING whose process on this host is gone; their ids.

    Runs of other hosts, and runs without the pid tag, are left as they are: nothing here can
    tell whether they still run.
    """
    query = f"attributes.status = 'RUNNING' and tags.stage = '{stage.replace(chr(39), '')}'"
    host, ended = socket.gethostname(), []
    for r in client.search_runs([experiment_id], filter_string=query, max_results=200):
        tags = r.data.tags
        pid = tags.get(PID_TAG, "")
        if tags.get(HOST_TAG) == host and pid.isdigit() and not _process_alive(int(pid)):
            client.set_tag(r.info.run_id, "neuroplan.ended", "KILLED at the next start: its process was gone")
            client.set_terminated(r.info.run_id, "KILLED")
            ended.append(r.info.run_id)
    return ended


@contextlib.contextmanager
def _lifecycle(client: Any, run: Run, terminate: bool) -> Iterator[Run]:
    """Yield ``run``; mark it FINISHED / FAILED / KILLED (Ctrl-C) when ``terminate``."""
    status = "FINISHED"
    try:
        yield run
    except KeyboardInterrupt:
        status = "KILLED"
        raise
    except BaseException:
        status = "FAILED"
        raise
    finally:
        if terminate:
            run._safe("set_terminated", client.set_terminated, run.run_id, status)


@contextlib.contextmanager
def start_run(
    cfg: TrackingConfig,
    stage: str,
    variant: str | None,
    params_hash: str,
    git_commit: str | None,
    tracking_uri: str | None,
    project_dir: Path,
) -> Iterator[Run]:
    """Open a new run in ``cfg.experiment`` tagged stage/variant/git_commit/params_hash.

    ``cfg.enabled is False`` yields a no-op :class:`Run` and touches nothing on disk.
    The run ends FINISHED, FAILED on an exception, or KILLED on Ctrl-C; one whose process was
    killed outright is ended KILLED when the stage next starts on the same host.
    """
    if not cfg.enabled:
        yield Run()
        return
    client, experiment_id = _open(cfg, tracking_uri, project_dir)
    run = _new_run(client, experiment_id, _base_tags(stage, variant, params_hash, git_commit), stage)
    with _lifecycle(client, run, terminate=True):
        yield run


def _new_run(client: Any, experiment_id: str, tags: Mapping[str, str | None], stage: str) -> Run:
    """A new RUNNING run with ``tags`` (``None`` values left out; ``mlflow.runName`` names it) and
    this process's id and host, after ending the runs of ``stage`` whose process is gone."""
    try:
        _end_orphans(client, experiment_id, stage)
    except Exception as exc:  # tidying only: never fail a stage for it
        log.warning("tracking: could not end the runs of dead %s processes (%s)", stage, type(exc).__name__)
    tags = {k: v for k, v in tags.items() if v is not None}
    tags |= {PID_TAG: str(os.getpid()), HOST_TAG: socket.gethostname()}
    try:
        info = client.create_run(experiment_id, tags=tags, run_name=tags["mlflow.runName"]).info
    except Exception as exc:
        raise NeuroplanError(
            f"MLflow: cannot create a run for stage {stage} ({type(exc).__name__})"
        ) from None
    return Run(client, info.run_id)


def find_run(
    cfg: TrackingConfig,
    tags: Mapping[str, str],
    tracking_uri: str | None,
    project_dir: Path,
) -> str | None:
    """Id of the newest active run whose tags equal ``tags`` (e.g. ``{"stage": "train_tm_rectify",
    "variant": "TM1"}``), or None (also when tracking is disabled or the store has no such experiment)."""
    if not cfg.enabled:
        return None
    client, experiment_id = _open(cfg, tracking_uri, project_dir)
    return _find(client, experiment_id, tags)


def _find(client: Any, experiment_id: str, tags: Mapping[str, str]) -> str | None:
    query = " and ".join(f"tags.`{k}` = '{str(v).replace(chr(39), '')}'" for k, v in tags.items())
    try:
        runs = client.search_runs(
            [experiment_id], filter_string=query, order_by=["attributes.start_time DESC"], max_results=1
        )
    except Exception as exc:  # logging only: the caller starts a new run rather than fail the stage
        log.warning("MLflow: searching runs failed (%s); starting a new run", type(exc).__name__)
        return None
    return runs[0].info.run_id if runs else None


def _mark_experiment_kind(client: Any, exp: Any) -> None:
    """Tag an experiment made before :data:`EXPERIMENT_TAGS` existed (or whose kind the UI only
    guessed, "..._inferred") so that the UI opens it in its model-training view."""
    kind = exp.tags.get(EXPERIMENT_KIND_TAG)
    if kind is None or kind.endswith("_inferred") or kind == "no_inferred_type":
        with contextlib.suppress(Exception):  # cosmetic: never worth failing a stage over
            for key, value in EXPERIMENT_TAGS.items():
                client.set_experiment_tag(exp.experiment_id, key, value)


def _variant_tags(base: Mapping[str, str | None], name: str) -> dict[str, str | None]:
    return {**base, KIND_TAG: VARIANT_RUN, "mlflow.runName": name}


def _child_tags(base: Mapping[str, str | None], parent: Run, kind: str, name: str) -> dict[str, str | None]:
    return {**base, KIND_TAG: kind, PARENT_TAG: parent.run_id, "mlflow.runName": name}


@contextlib.contextmanager
def start_phase_run(
    cfg: TrackingConfig,
    stage: str,
    variant: str,
    phase: str,
    init_sha256: str | None,
    params_hash: str,
    git_commit: str | None,
    tracking_uri: str | None,
    project_dir: Path,
) -> Iterator[Run]:
    """A training phase's run ``"<variant> · <phase>"``, nested under its variant run.

    The variant run is the one whose model is the phase's starting checkpoint ``init_sha256`` (the
    previous phase's output); when no run produced that checkpoint (the first phase, a start trained
    with tracking off or another store, or a chain that has since moved on) a new variant run named
    ``variant`` is started. Call :meth:`Run.record_model` once the checkpoint is written. The variant
    run ends with its latest phase's status (FINISHED, FAILED, KILLED), so a killed phase leaves
    neither RUNNING.
    """
    if not cfg.enabled:
        yield Run()
        return
    client, experiment_id = _open(cfg, tracking_uri, project_dir)
    base = _base_tags(stage, variant, params_hash, git_commit)
    found = init_sha256 and _find(
        client, experiment_id, {KIND_TAG: VARIANT_RUN, "variant": variant, MODEL_TAG: init_sha256}
    )
    parent = (
        Run(client, found) if found else _new_run(client, experiment_id, _variant_tags(base, variant), stage)
    )
    tags = {
        **_child_tags(base, parent, PHASE_RUN, f"{variant} · {phase}"),
        "phase": phase,
        INIT_TAG: init_sha256,
    }
    with _lifecycle(client, parent, terminate=True):  # also when the child cannot be created
        child = _new_run(client, experiment_id, tags, stage)
        child.parent = parent
        with _lifecycle(client, child, terminate=True):
            yield child


@contextlib.contextmanager
def log_to_model_run(
    cfg: TrackingConfig,
    stage: str,
    variant: str,
    model_sha256: str,
    params_hash: str,
    git_commit: str | None,
    tracking_uri: str | None,
    project_dir: Path,
    detail: bool = True,
) -> Iterator[tuple[Run, Run]]:
    """``(variant run, detail run)`` for a stage that evaluated the checkpoint ``model_sha256``.

    The variant run is the newest run of ``variant`` whose model tag is ``model_sha256``: the run that
    produced exactly this checkpoint, whatever was trained since. When none did (the checkpoint came
    from a DVC cache filled beside another store, or was trained with tracking off), a new variant run
    ``"<variant> (evaluated; no training run)"`` with that tag is started instead of attaching to a
    wrong one; the model's later evaluation stages then find it. Log the short comparison metrics on
    the variant run (its params and status stay as they were; ``<stage>.params_hash`` and
    ``<stage>.git_commit`` tags are added) and the rest on the detail run, a child
    ``"<variant> · <stage>"`` (a no-op run when ``detail`` is False).
    """
    if not cfg.enabled:
        yield Run(), Run()
        return
    client, experiment_id = _open(cfg, tracking_uri, project_dir)
    base = {**_base_tags(stage, variant, params_hash, git_commit), MODEL_TAG: model_sha256}
    found = _find(client, experiment_id, {KIND_TAG: VARIANT_RUN, "variant": variant, MODEL_TAG: model_sha256})
    if found:
        parent = Run(client, found)
    else:
        log.info("tracking: no run of %s produced model %s; starting one", variant, model_sha256[:12])
        name = f"{variant} (evaluated; no training run)"
        parent = _new_run(client, experiment_id, _variant_tags(base, name), stage)
    parent.set_tags({f"{stage}.params_hash": params_hash, f"{stage}.git_commit": git_commit})
    name = f"{variant} · {stage}"
    with _lifecycle(client, parent, terminate=not found):
        tags = _child_tags(base, parent, EVALUATION_RUN, name)
        child = _new_run(client, experiment_id, tags, stage) if detail else Run()
        with _lifecycle(client, child, terminate=detail):
            yield parent, child


# Short metric names on a variant run (docs/TRACKING.md), so that ``mlflow ui`` compares the
# variants' Table 2 numbers and timing in a handful of columns: ``<metric>_<mode>_<setup>`` for c
# (collision %) and m (success %) per mode (cfg: joint configurations, ik: EE points through IK) and
# setup (free: no obstacle, obs: one box); ``hyb_`` in front for the ``<TM>+hybrid`` row; ``ms_tm``,
# ``ms_tm_batch``, ``ms_hyb``: median planning time per query (single, within a batch, + hybrid).
# Keyed by names.py's names, spelled out so that no data stage depends on names.py through this
# module; tests/unit/test_tracking.py holds them equal.
RUN_METRICS: tuple[str, ...] = ("c", "m")  # Table 2's collision and success rates (percent)
MODE_SHORT: dict[str, str] = {"cfg": "cfg", "ee_ik": "ik"}
SETUP_SHORT: dict[str, str] = {"no_obstacle": "free", "obstacle": "obs"}
HYBRID_PREFIX = "hyb_"
TIMING_NAMES: dict[str, str] = {"single": "ms_tm", "batched": "ms_tm_batch", "hybrid": "ms_hyb"}


def run_metric_name(metric: str, mode: str, setup: str, prefix: str = "") -> str:
    """E.g. ``("c", "ee_ik", "obstacle", "hyb_")`` -> ``"hyb_c_ik_obs"``."""
    return f"{prefix}{metric}_{MODE_SHORT[mode]}_{SETUP_SHORT[setup]}"


def table2_run_metrics(sim: dict, prefix: str = "") -> dict[str, float]:
    """``{mode: {setup: {metric: value}}}`` (an evaluation's ``sim`` block) -> the short names of
    :data:`RUN_METRICS`; modes and setups without a short name (none today) are left out."""
    return {
        run_metric_name(metric, mode, setup, prefix): float(vals[metric])
        for mode, per_setup in sim.items()
        if mode in MODE_SHORT
        for setup, vals in per_setup.items()
        if setup in SETUP_SHORT
        for metric in RUN_METRICS
        if metric in vals
    }


def timing_run_metrics(frame: Any, variant: str) -> dict[str, float]:
    """The variant's median times (ms) from the timing table (a DataFrame: planner, kind, median_ms)."""
    rows = {
        "single": (frame.planner == variant) & (frame.kind == "single"),
        "batched": (frame.planner == variant) & frame.kind.str.startswith("batched"),
        "hybrid": (frame.planner == f"{variant}+hybrid") & (frame.kind == "single"),
    }
    return {
        TIMING_NAMES[what]: float(frame.loc[mask, "median_ms"].iloc[0])
        for what, mask in rows.items()
        if mask.any()
    }


__all__ = [
    "Run",
    "check_store",
    "default_tracking_uri",
    "find_run",
    "flatten_params",
    "git_commit",
    "log_to_model_run",
    "run_metric_name",
    "start_phase_run",
    "start_run",
    "table2_run_metrics",
    "timing_run_metrics",
]
