"""The simulator's one-time compile (issue 17): said when it happens, never counted as study time.

Real processes on a real numba cache: ``NUMBA_CACHE_DIR`` (which ``sim._jit`` honours first)
points at an empty directory, so the cache is truly cold.
"""

from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path

import pytest

from services.studies.testing import HOVER, REPO, python_env
from sim.compile import MESSAGE


def _run(args: list[str], cache: Path) -> tuple[subprocess.CompletedProcess[str], float]:
    env = python_env(PYTHONPATH=str(REPO), NUMBA_CACHE_DIR=str(cache))
    env.pop("HUSHTUNE_DATABASE_URL", None)
    start = time.monotonic()
    proc = subprocess.run(
        [sys.executable, *args], cwd=REPO, env=env, capture_output=True, text=True, timeout=600
    )
    return proc, time.monotonic() - start


def test_an_empty_cache_is_cold_without_compiling(tmp_path: Path) -> None:
    """``--check`` says cold (exit 1) for an empty cache, and takes no compile to say it."""
    proc, wall = _run(["-m", "sim.compile", "--check"], tmp_path)
    assert (proc.returncode, proc.stdout.strip()) == (1, "cold")
    assert wall < 10.0
    assert not any(tmp_path.rglob("*.nbi"))  # nothing was compiled


@pytest.mark.slow
def test_a_cold_tune_says_it_compiles_and_does_not_count_the_compile(tmp_path: Path) -> None:
    """A tune on a cold cache prints the message and compiles (tens of seconds), yet its study's
    active time holds only the evaluations; the next tune on the now warm cache says nothing."""
    cache = tmp_path / "numba-cache"
    cache.mkdir()
    mission = tmp_path / "hover.json"
    mission.write_text(json.dumps({"waypoints": HOVER}))
    tune = ["-m", "services.cli", "tune", "--mission", str(mission), "--algorithm", "random",
            "--max-evals", "12", "--workers", "2", "--json"]

    cold, cold_wall = _run([*tune, "--db", f"sqlite:///{tmp_path / 'cold.db'}"], cache)
    assert cold.returncode == 0, cold.stderr
    assert MESSAGE in cold.stderr
    assert any(cache.rglob("*.nbi"))  # it really compiled, into the empty cache
    active = json.loads(cold.stdout)["active_seconds"]
    assert cold_wall > 15.0  # a compile (about a minute): else this test proves nothing
    assert active < 5.0 < cold_wall - active  # 12 hover evaluations take well under a second

    warm, _ = _run([*tune, "--db", f"sqlite:///{tmp_path / 'warm.db'}"], cache)
    assert warm.returncode == 0, warm.stderr
    assert MESSAGE not in warm.stderr
