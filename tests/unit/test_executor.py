"""Executors: the same results in the caller's order on local processes and on a real Ray instance;
a task's exception reaches the caller as itself; a task whose worker dies is retried by Ray; a
Ray address where nothing answers is a one-line error before Ray is started."""

from __future__ import annotations

import os
import socket
import sys
from pathlib import Path

import pytest

from neuroplan.errors import ConfigError, NeuroplanError
from neuroplan.executor import LocalExecutor, RayExecutor, make_executor


def square(x: int) -> int:
    return x * x


def fail_on_three(x: int) -> int:
    if x == 3:
        raise NeuroplanError(f"item {x}: cannot be done")
    return x


def die_once(marker: str) -> str:
    """Kills its own worker process the first time (a lost node), answers the second time."""
    if not Path(marker).exists():
        Path(marker).touch()
        os._exit(1)
    return "retried"


def _collect(executor, fn, items) -> dict[int, object]:
    out: dict[int, object] = {}
    executor.map(fn, items, out.__setitem__)
    return out


@pytest.fixture
def ray_executor(ray_instance) -> RayExecutor:  # noqa: ARG001 (the session's Ray instance, started)
    import ray.cloudpickle

    # Ray workers cannot import this test module by name; ship its functions by value instead.
    ray.cloudpickle.register_pickle_by_value(sys.modules[__name__])
    return RayExecutor()


def test_every_executor_returns_every_result_under_its_index(ray_executor) -> None:
    items = list(range(7))
    want = {k: k * k for k in items}
    for executor in (LocalExecutor(1), LocalExecutor(2), ray_executor):
        assert _collect(executor, square, items) == want, executor.name
    assert _collect(ray_executor, square, []) == {}


def test_a_task_error_is_the_same_exception_everywhere(ray_executor) -> None:
    messages = []
    for executor in (LocalExecutor(1), LocalExecutor(2), ray_executor):
        with pytest.raises(NeuroplanError) as info:
            _collect(executor, fail_on_three, list(range(6)))
        messages.append(str(info.value))
    assert messages == ["item 3: cannot be done"] * 3


def test_ray_retries_a_task_whose_worker_died(ray_executor, tmp_path: Path) -> None:
    marker = tmp_path / "died-once"
    assert _collect(ray_executor, die_once, [str(marker)]) == {0: "retried"}
    assert marker.exists()


def test_unknown_executor_is_a_config_error() -> None:
    with pytest.raises(ConfigError, match="executor 'dask': not one of local, ray"):
        make_executor("dask")


def _free_port() -> int:
    """A local TCP port nothing listens on (bound, read, released)."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.parametrize(
    ("address", "needle"),
    [(None, "no Ray cluster answers"), ("ray://", "not host:port"), ("10.0.0.5", "not host:port")],
)
def test_a_bad_ray_address_is_one_line_before_ray_init(address: str | None, needle: str) -> None:
    """Ray's own client retries a dead address for minutes, deaf to Ctrl-C; the probe answers first."""
    pytest.importorskip("ray")
    address = address or f"127.0.0.1:{_free_port()}"
    with pytest.raises(ConfigError) as exc:
        RayExecutor(address)
    msg = str(exc.value)
    assert needle in msg and address in msg and "\n" not in msg, msg
