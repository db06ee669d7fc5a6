"""`hushtune serve`: embedded mode on a brand-new SQLite file, bound to 127.0.0.1 by default."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import httpx
import pytest


@pytest.mark.slow
def test_serve_embedded_starts_and_stops(tmp_path: Path) -> None:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    db = f"sqlite:///{tmp_path / 'h.db'}"
    env = {**os.environ, "HUSHTUNE_DATABASE_URL": db}
    proc = subprocess.Popen(
        [sys.executable, "-m", "services.cli", "serve", "--port", str(port), "--workers", "1"],
        env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
    )  # fmt: skip
    try:
        deadline = time.time() + 60
        health = None
        while time.time() < deadline and health is None:
            try:
                health = httpx.get(f"http://127.0.0.1:{port}/health", timeout=1.0).json()
            except httpx.HTTPError:
                time.sleep(0.2)
        assert health == {"status": "ok", "database": "ok", "broker": "not_used", "executor": "local"}
        assert httpx.get(f"http://127.0.0.1:{port}/api/v1/studies").status_code == 401
        assert "plotly.min.js" in httpx.get(f"http://127.0.0.1:{port}/dashboard").text
    finally:
        proc.send_signal(signal.SIGINT)
        out, _ = proc.communicate(timeout=60)
    assert proc.returncode == 0, out
    assert "embedded" in out and f"http://127.0.0.1:{port}" in out


def test_distributed_mode_refuses_unknown_schema(tmp_path: Path) -> None:
    from services.cli import main

    db = f"sqlite:///{tmp_path / 'blank.db'}"
    assert main(["serve", "--db", db, "--mode", "distributed", "--port", "1"]) == 2
