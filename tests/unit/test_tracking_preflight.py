"""The tracking store is checked before a stage does any work: an unreachable server is one line in
seconds, not minutes of MLflow retries (issue 14 item 4). Real sockets and a real sqlite store."""

from __future__ import annotations

import contextlib
import http.server
import socket
import sys
import threading
from collections.abc import Iterator
from pathlib import Path

import pytest
from procs import on_read_only_disk

from neuroplan.config import TrackingConfig
from neuroplan.errors import NeuroplanError
from neuroplan.pipeline.context import StageContext
from neuroplan.tracking import check_store


def _closed_port() -> int:
    """A local port with nothing listening (bound, then released)."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture
def server(request) -> Iterator[str]:
    """A real HTTP server answering every request with ``request.param`` (a status code)."""
    status = request.param

    class Handler(http.server.BaseHTTPRequestHandler):
        def do_GET(self) -> None:
            self.send_response(status)
            self.end_headers()
            self.wfile.write(b"{}")

        def log_message(self, *args) -> None:
            pass

    httpd = http.server.HTTPServer(("127.0.0.1", 0), Handler)
    threading.Thread(target=httpd.serve_forever, daemon=True).start()
    yield f"http://127.0.0.1:{httpd.server_address[1]}"
    httpd.shutdown()


@pytest.mark.parametrize("uri", ["http://127.0.0.1:9", "closed"])
def test_unreachable_server_fails_fast_in_one_line(uri: str, tmp_path: Path) -> None:
    uri = f"http://127.0.0.1:{_closed_port()}" if uri == "closed" else uri
    with pytest.raises(NeuroplanError) as info:
        check_store(TrackingConfig(), uri, tmp_path)
    msg = str(info.value)
    assert "\n" not in msg and uri in msg and "unreachable" in msg
    assert "MLFLOW_TRACKING_URI" in msg and "tracking.enabled: false" in msg  # names the fix


def test_silent_server_is_given_up_after_the_tries(tmp_path: Path) -> None:
    # A socket that accepts connections but never answers: each try times out, then one line.
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen(8)
        uri = f"http://127.0.0.1:{s.getsockname()[1]}"
        with pytest.raises(NeuroplanError, match=r"unreachable \(timed out; 2 tries, 0.5 s timeout\)"):
            check_store(TrackingConfig(), uri, tmp_path, timeout_s=0.5, tries=2)
        s.setblocking(False)
        attempts = 0
        with contextlib.suppress(BlockingIOError):
            while True:
                s.accept()[0].close()
                attempts += 1
    assert attempts == 2  # both tries reached the socket, and no more


@pytest.mark.parametrize("server", [503], indirect=True)
def test_server_error_is_reported(server: str, tmp_path: Path) -> None:
    with pytest.raises(NeuroplanError, match="HTTP 503"):
        check_store(TrackingConfig(), server, tmp_path, timeout_s=1, tries=1)


def test_sqlite_store_passes_and_disabled_touches_nothing(tmp_path: Path) -> None:
    check_store(TrackingConfig(experiment="preflight"), None, tmp_path)  # embedded store: created
    assert (tmp_path / "mlflow.db").is_file()
    empty = tmp_path / "off"
    empty.mkdir()
    check_store(TrackingConfig(enabled=False), "http://127.0.0.1:9", empty)
    assert list(empty.iterdir()) == []


def test_store_lost_during_a_stage_is_given_up_after_one_slow_failure(monkeypatch) -> None:
    """A store that dies mid-stage costs one failed call, not one per epoch (each of which MLflow
    would retry for minutes); the stage itself goes on."""
    from mlflow.tracking import MlflowClient

    from neuroplan.tracking import Run

    hits = []

    class Handler(http.server.BaseHTTPRequestHandler):
        def do_POST(self) -> None:
            hits.append(self.path)
            self.send_response(503)
            self.end_headers()

        def log_message(self, *args) -> None:
            pass

    httpd = http.server.HTTPServer(("127.0.0.1", 0), Handler)
    threading.Thread(target=httpd.serve_forever, daemon=True).start()
    monkeypatch.setenv("MLFLOW_HTTP_REQUEST_MAX_RETRIES", "0")  # this test's stand-in for minutes of retries
    try:
        run = Run(MlflowClient(tracking_uri=f"http://127.0.0.1:{httpd.server_address[1]}"), "run-id")
        run.give_up_after_s = 0.0  # any failure counts as slow here
        for epoch in range(5):
            run.log_metrics({"loss": 1.0 / (epoch + 1)}, step=epoch)  # never raises
        run.set_tags({"a": "b"})
    finally:
        httpd.shutdown()
    assert len(hits) == 1, hits


def test_stage_context_preflight(tmp_path: Path) -> None:
    ctx = StageContext(TrackingConfig(), "http://127.0.0.1:9", tmp_path, "h")
    with pytest.raises(NeuroplanError, match="unreachable"):
        ctx.preflight()


def test_sqlite_store_in_a_read_only_folder_is_one_line(tmp_path: Path) -> None:
    """MLflow retries a sqlite store it cannot write for minutes, then prints a long traceback."""
    ro = tmp_path / "ro"
    check = (
        "import sys; from pathlib import Path; from neuroplan.config import TrackingConfig; "
        "from neuroplan.pipeline.context import exit_on_user_error; "
        "from neuroplan.tracking import check_store; "
        "exit_on_user_error(lambda: check_store(TrackingConfig(), sys.argv[1], Path.cwd()))"
    )
    uri = f"sqlite:///{ro / 'x.db'}"
    out, left = on_read_only_disk(ro, [sys.executable, "-c", check, uri], cwd=tmp_path, timeout=300)
    lines = [ln for ln in out.stderr.splitlines() if ln.strip()]
    assert out.returncode == 1 and len(lines) == 1, out.stderr[-3000:]
    assert lines[0].startswith(f"error: MLflow store {uri}: cannot write {ro} (Read-only file system)"), lines
    assert "tracking.enabled: false" in lines[0] and left == []
