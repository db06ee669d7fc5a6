"""Error answers keep the keep-alive connection usable, and each writes one log line with its request id.

Measured on a real `hushtune serve` subprocess with one persistent `http.client` connection: a
client that reuses its connection after a 5xx must not find it dropped without `Connection:
close` (uvicorn drops it whenever an exception escapes the application, and logs a second
traceback). The database outage is real: connections to the server's own PostgreSQL database are
refused and cut (`ALLOW_CONNECTIONS false` + `pg_terminate_backend`); the shared server stays up.
"""

from __future__ import annotations

import http.client
import os
import re
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import pytest
from sqlalchemy import create_engine, text
from sqlalchemy.pool import NullPool

from services.keys import create_key
from services.store.testing import POSTGRES_ADMIN_URL, fresh_postgres_url, migrated_store, postgres_available

ROOT = Path(__file__).resolve().parents[2]

# The real `serve` command, with one read of the missions replaced by a fault nobody expected.
FAULTY_SERVE = """
import sys
from services.store import queries
def list_missions(*args, **kwargs):
    raise RuntimeError("injected fault")
queries.list_missions = list_missions
from services.cli import main
sys.exit(main())
"""


@contextmanager
def serve(db_url: str, log: Path, *, code: str | None = None) -> Iterator[int]:
    """`hushtune serve --mode distributed` on a free port, stdout and stderr into `log`; yield the port."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    start = ["-c", code] if code else ["-m", "services.cli"]
    args = [sys.executable, *start, "serve", "--db", db_url, "--mode", "distributed", "--port", str(port)]
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    with log.open("w") as out:
        proc = subprocess.Popen(args, stdout=out, stderr=subprocess.STDOUT, env=env)
        try:
            deadline = time.monotonic() + 60
            while True:
                try:
                    socket.create_connection(("127.0.0.1", port), timeout=0.5).close()
                    break
                except OSError:
                    assert proc.poll() is None and time.monotonic() < deadline, log.read_text()
                    time.sleep(0.1)
            yield port
        finally:
            proc.send_signal(signal.SIGINT)
            proc.wait(timeout=30)


class Client:
    """One persistent HTTP/1.1 connection; each answer records the client port it came on."""

    def __init__(self, port: int, key: str) -> None:
        self.conn = http.client.HTTPConnection("127.0.0.1", port, timeout=10)
        self.auth = {"Authorization": f"Bearer {key}"}

    def request(
        self, method: str, path: str, *, request_id: str, body: bytes | None = None, auth: bool = True
    ) -> tuple[int, dict[str, str], bytes, int]:
        headers = {
            "X-Request-ID": request_id,
            "Content-Type": "application/json",
            **(self.auth if auth else {}),
        }
        self.conn.request(method, path, body=body, headers=headers)
        r = self.conn.getresponse()
        data = r.read()
        assert self.conn.sock is not None, "the server closed the connection"
        return r.status, {k.lower(): v for k, v in r.getheaders()}, data, self.conn.sock.getsockname()[1]


def _lines_naming(log: str, request_id: str) -> list[str]:
    return [line for line in log.splitlines() if request_id in line]


@pytest.mark.slow
def test_503_in_a_database_outage_keeps_the_connection_and_logs_one_warning(tmp_path: Path) -> None:
    if not postgres_available():
        pytest.skip("PostgreSQL is not running on 127.0.0.1:5432")
    admin = create_engine(POSTGRES_ADMIN_URL, isolation_level="AUTOCOMMIT", poolclass=NullPool)
    with fresh_postgres_url("hushtune_conn") as url:
        name = url.rsplit("/", 1)[1]
        store = migrated_store(url)
        key, _ = create_key(store, "client", "read,write")
        store.dispose()
        log = tmp_path / "serve.log"
        try:
            with serve(url, log) as port:
                c = Client(port, key)
                status, _, _, local = c.request("GET", "/api/v1/studies", request_id="before")
                assert status == 200
                with admin.connect() as conn:  # the outage: refuse new connections, cut the open ones
                    conn.execute(text(f'ALTER DATABASE "{name}" ALLOW_CONNECTIONS false'))
                    conn.execute(
                        text(
                            f"SELECT pg_terminate_backend(pid) FROM pg_stat_activity WHERE datname = '{name}'"
                        )
                    )
                outage = [f"outage-{i}" for i in range(3)]
                for rid in outage:
                    status, headers, body, port_now = c.request("GET", "/api/v1/studies", request_id=rid)
                    assert status == 503 and b'"code":"unavailable"' in body
                    assert headers["x-request-id"] == rid and headers.get("connection") != "close"
                    assert port_now == local  # the same connection, still open
                with admin.connect() as conn:
                    conn.execute(text(f'ALTER DATABASE "{name}" ALLOW_CONNECTIONS true'))
                status, headers, _, port_now = c.request("GET", "/api/v1/studies", request_id="after")
                assert (status, port_now) == (200, local)
                # Other early answers keep it too: 401 before a malformed body is read, 413 for a
                # body over the cap (refused from its Content-Length), 404.
                for method, path, body, auth, expected in (
                    ("POST", "/api/v1/studies", b'{"name": ', False, 401),
                    ("POST", "/api/v1/studies", b" " * (300 * 1024), True, 413),
                    ("GET", "/api/v1/studies/99", None, True, 404),
                ):
                    status, headers, _, port_now = c.request(
                        method, path, request_id="early", body=body, auth=auth
                    )
                    assert (status, port_now) == (expected, local) and headers.get("connection") != "close"
                # A generated id when the client sends none, or one unfit for a log line.
                c.conn.request("GET", "/api/v1/studies", headers={**c.auth, "X-Request-ID": "bad id\tx"})
                r = c.conn.getresponse()
                r.read()
                assert re.fullmatch(r"[0-9a-f]{32}", r.getheader("x-request-id") or "")
        finally:
            with admin.connect() as conn:
                conn.execute(text(f'ALTER DATABASE "{name}" ALLOW_CONNECTIONS true'))
            admin.dispose()
    out = log.read_text()
    for rid in outage:
        lines = _lines_naming(out, rid)
        assert len(lines) == 1 and " WARNING hushtune.api: 503 GET /api/v1/studies" in lines[0], out
    assert "Traceback" not in out and "Exception in ASGI application" not in out, out


@pytest.mark.slow
def test_500_keeps_the_connection_and_logs_one_traceback(tmp_path: Path) -> None:
    url = f"sqlite:///{tmp_path / 'api.db'}"
    store = migrated_store(url)
    key, _ = create_key(store, "client", "read")
    store.dispose()
    log = tmp_path / "serve.log"
    with serve(url, log, code=FAULTY_SERVE) as port:
        c = Client(port, key)
        status, _, _, local = c.request("GET", "/api/v1/studies", request_id="first")
        assert status == 200
        status, headers, body, port_now = c.request("GET", "/api/v1/missions", request_id="boom-1")
        assert status == 500 and b'"code":"internal_error"' in body and b"injected" not in body
        assert headers["x-request-id"] == "boom-1" and headers.get("connection") != "close"
        assert port_now == local
        status, _, _, port_now = c.request("GET", "/api/v1/studies", request_id="next")
        assert (status, port_now) == (200, local)
    out = log.read_text()
    lines = _lines_naming(out, "boom-1")
    assert len(lines) == 1 and " ERROR hushtune.api: 500 GET /api/v1/missions" in lines[0], out
    assert out.count("Traceback") == 1 and out.count("RuntimeError: injected fault") == 1, out
    assert "Exception in ASGI application" not in out, out


def test_a_stream_failing_midway_ends_cleanly_and_logs_once(
    settings, store, keys, monkeypatch: pytest.MonkeyPatch, caplog: pytest.LogCaptureFixture
) -> None:
    """An exception after the response started cannot become a 500: it is logged once and the
    event stream ends (a valid end of a stream), so the connection stays usable."""
    import httpx
    from fastapi.testclient import TestClient

    from api import sse
    from api.app import create_app
    from api.present import events
    from tests.api.conftest import MINIMAL_SPEC
    from tests.api.helpers import live_api

    app = create_app(settings, store)
    with TestClient(app) as c:
        sid = c.post("/api/v1/studies", json=MINIMAL_SPEC, headers=keys.owner).json()["id"]
    polls = {"n": 0}
    real = events._snapshot

    def failing_snapshot(*args, **kwargs):  # type: ignore[no-untyped-def]
        polls["n"] += 1
        if polls["n"] > 1:
            raise RuntimeError("injected stream fault")
        return real(*args, **kwargs)

    monkeypatch.setattr(events, "_snapshot", failing_snapshot)
    caplog.set_level("INFO", logger="hushtune.api")
    with live_api(app) as base, httpx.Client(base_url=base, timeout=10) as http:
        r = http.get(f"/api/v1/studies/{sid}/events", headers={**keys.owner, "X-Request-ID": "midway"})
        assert r.status_code == 200 and [e["event"] for e in sse.parse(r.text)] == ["progress"]
        assert http.get("/api/v1/studies", headers=keys.owner).status_code == 200  # same client, kept alive
        assert app.state.streams.held(f"key:{keys.ids['owner']}") == 0
    records = [rec for rec in caplog.records if "midway" in rec.getMessage()]
    assert len(records) == 1 and records[0].exc_info is not None
    assert "after the response started" in records[0].getMessage()
