"""Where independent, seeded work items run: this process, local worker processes, or Ray.

Data shards and batches of simulator episodes are pure functions of their arguments, so the
executor decides only *where* they run, never *what* they return: the same items give the same
results with any executor (tests compare the bytes). Every executor calls ``fn(item)`` for each
item and hands the results back to the caller, in the driver process, through ``on_result(k,
value)`` as they complete; the caller writes the outputs (atomically), so a Ray worker needs no
shared file system.

- ``local``: ``workers`` spawned processes (``0`` = all cores; one item or one worker runs in this
  process). Workers end when the driver dies, so a killed run leaves no orphans.
- ``ray``: one Ray task per item. :func:`make_executor` connects to ``address`` (the caller passes
  ``RAY_ADDRESS``, Ray's own convention) or, without one, starts a local Ray instance with
  ``workers`` CPUs. The address is probed first (a TCP connect with a short timeout,
  :func:`check_ray_address`): Ray's own client retries a dead address for minutes and ignores
  Ctrl-C while it does. A task whose worker dies is retried by Ray (``RAY_TASK_RETRIES``); an exception
  raised inside a task reaches the caller as the original exception, so a user error prints the
  same one line as locally.
"""

from __future__ import annotations

import logging
import os
import socket
import threading
import time
from collections.abc import Callable, Sequence
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import dataclass
from multiprocessing import get_context
from typing import Any, Protocol

from neuroplan.errors import ConfigError

EXECUTORS = ("local", "ray")
PARENT_POLL_S = 0.2  # how often a local worker checks that its parent is still alive
RAY_TASK_RETRIES = 3  # retries of a task whose worker process died (Ray's default, made explicit)
RAY_CONNECT_TIMEOUT_S = 3.0  # a reachable Ray head accepts a TCP connection in milliseconds
RAY_WAIT_POLL_S = 0.5  # ray.wait returns this often, so that Ctrl-C reaches the driver at once
RAY_SPECIAL_ADDRESSES = ("auto", "local")  # resolved by Ray itself, nothing to probe
OnResult = Callable[[int, Any], None]


class Executor(Protocol):
    name: str

    def map(self, fn: Callable[[Any], Any], items: Sequence[Any], on_result: OnResult) -> None:
        """Call ``fn(items[k])`` for every k; ``on_result(k, value)`` in the driver as each ends."""
        ...


def _exit_with_parent(parent_pid: int) -> None:
    """Worker initializer: end this worker as soon as the parent is gone (SIGTERM, SIGKILL, crash).

    Without it a killed parent's workers would finish their current item first.
    """

    def watch() -> None:
        while os.getppid() == parent_pid:
            time.sleep(PARENT_POLL_S)
        os._exit(1)

    threading.Thread(target=watch, name="exit-with-parent", daemon=True).start()


@dataclass(frozen=True)
class LocalExecutor:
    """``workers`` spawned processes; in this process when there is one worker or one item."""

    workers: int = 0
    name: str = "local"

    def map(self, fn: Callable[[Any], Any], items: Sequence[Any], on_result: OnResult) -> None:
        workers = min(self.workers or os.cpu_count() or 1, max(len(items), 1))
        if workers <= 1:
            for k, item in enumerate(items):
                on_result(k, fn(item))
            return
        # spawn: PyBullet clients and OMPL do not survive a fork of a parent that holds them.
        with ProcessPoolExecutor(
            workers, mp_context=get_context("spawn"), initializer=_exit_with_parent, initargs=(os.getpid(),)
        ) as pool:
            pending = {pool.submit(fn, item): k for k, item in enumerate(items)}
            try:
                while pending:
                    done, _ = wait(pending, return_when=FIRST_COMPLETED)
                    for fut in done:
                        on_result(pending.pop(fut), fut.result())
            except BaseException:
                for fut in pending:
                    fut.cancel()
                raise


def check_ray_address(address: str, timeout_s: float = RAY_CONNECT_TIMEOUT_S) -> None:
    """One-line ConfigError, within ``timeout_s``, when nothing listens at the Ray ``address``.

    ``address``: ``host:port`` (a head node's GCS), ``ray://host:port`` (Ray Client), or ``auto`` /
    ``local``, which Ray resolves itself and are not probed.
    """
    if address in RAY_SPECIAL_ADDRESSES:
        return
    host, sep, port = address.split("://", 1)[-1].rpartition(":")
    if not sep or not host or not port.isdigit():
        raise ConfigError(f"RAY_ADDRESS {address!r}: not host:port (e.g. 10.0.0.5:6379), 'auto' or 'local'")
    try:
        socket.create_connection((host.strip("[]"), int(port)), timeout=timeout_s).close()
    except OSError as exc:
        reason = exc.strerror or str(exc) or type(exc).__name__
        raise ConfigError(
            f"RAY_ADDRESS {address}: no Ray cluster answers ({reason}; {timeout_s:g} s timeout); "
            "start one (`ray start --head`) or unset RAY_ADDRESS"
        ) from None


class RayExecutor:
    """One Ray task per item on the cluster at ``address``, or on a local instance of ``workers`` CPUs."""

    name = "ray"

    def __init__(self, address: str | None = None, workers: int = 0) -> None:
        try:
            import ray
        except ImportError:
            raise ConfigError("executor 'ray' needs Ray: pip install -e '.[ray]'") from None
        self._ray = ray
        if address:
            check_ray_address(address)
        if not ray.is_initialized():
            # WARNING: Ray's INFO lines on stderr would bury a stage's one-line error.
            quiet = {"log_to_driver": False, "logging_level": logging.WARNING}
            if address:
                try:
                    ray.init(address=address, **quiet)
                except Exception as exc:
                    first = str(exc).splitlines()[0][:200] if str(exc) else ""
                    raise ConfigError(
                        f"RAY_ADDRESS {address}: cannot join the Ray cluster ({type(exc).__name__}: {first})"
                    ) from None
            else:
                cpus = workers or os.cpu_count() or 1
                ray.init(address="local", num_cpus=cpus, include_dashboard=False, **quiet)

    def map(self, fn: Callable[[Any], Any], items: Sequence[Any], on_result: OnResult) -> None:
        ray = self._ray
        task = ray.remote(max_retries=RAY_TASK_RETRIES, retry_exceptions=False)(fn)
        pending = {task.remote(item): k for k, item in enumerate(items)}
        try:
            while pending:
                # A timeout, so that the wait returns to Python and a SIGINT raises here at once.
                done, _ = ray.wait(list(pending), num_returns=1, timeout=RAY_WAIT_POLL_S)
                for ref in done:
                    k = pending.pop(ref)
                    try:
                        value = ray.get(ref)
                    except ray.exceptions.RayTaskError as exc:
                        # The worker's own exception (a NeuroplanError stays one line at the CLI).
                        raise exc.cause from None
                    on_result(k, value)
        except BaseException:
            for ref in pending:
                ray.cancel(ref, force=True)
            raise


def make_executor(name: str, workers: int = 0, address: str | None = None) -> Executor:
    """The executor called ``name`` (:data:`EXECUTORS`); ``address``: a Ray cluster (``ray`` only)."""
    if name == "local":
        return LocalExecutor(workers)
    if name == "ray":
        return RayExecutor(address, workers)
    raise ConfigError(f"executor {name!r}: not one of {', '.join(EXECUTORS)}")
