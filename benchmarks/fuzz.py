"""The API fuzzer of ``tests/api/fuzzing.py``, run longer, on SQLite and PostgreSQL.

Per backend: the sweep (every field with the edges of its type), ``--examples`` random single-field
corruptions (seeded) and ``--stateful`` schemathesis stateful scenarios. Prints the requests fuzzed
and the server errors seen, and writes ``benchmarks/results/fuzz.json``::

    {"requests_fuzzed": {"sqlite": n, "postgresql": n}, "server_errors_found": k,
     "server_errors": [...], "server_errors_fixed": [...], "failures": {...}, "seconds": {...}}

With ``--baseline DIR`` (a checkout of the code before the fixes, e.g. ``git worktree add /tmp/base
<commit>``) the same fuzzer also runs against that code, in a subprocess, and
``server_errors_fixed`` lists the server-error classes it had that this tree no longer has.

Usage: ``python benchmarks/fuzz.py [--examples 1000] [--stateful 30] [--baseline DIR]``
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import os
import subprocess
import sys
import tempfile
import time
from contextlib import ExitStack
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
FUZZING = ROOT / "tests" / "api" / "fuzzing.py"
# Run as a script, this directory comes first on sys.path, and its api.py would shadow the package.
sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != Path(__file__).resolve().parent]


def _fuzzing() -> Any:
    """The fuzzer module, loaded by path (so that a baseline tree without it can run it)."""
    spec = importlib.util.spec_from_file_location("hushtune_fuzzing", FUZZING)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module


def run_backend(backend: str, examples: int, stateful: int, seed: int) -> dict[str, Any]:
    """Fuzz one backend; the requests sent, the failures and the server-error classes."""
    from fastapi.testclient import TestClient
    from hypothesis import HealthCheck, given, settings
    from hypothesis import seed as hseed

    from api.app import create_app
    from api.settings import ApiSettings
    from services.keys import create_key
    from services.store.testing import fresh_postgres_url, migrated_store

    fz = _fuzzing()
    with ExitStack() as stack:
        if backend == "sqlite":
            url = f"sqlite:///{stack.enter_context(tempfile.TemporaryDirectory())}/fuzz.db"
        else:
            url = stack.enter_context(fresh_postgres_url("hushtune_fuzz"))
        store = migrated_store(url)
        stack.callback(store.dispose)
        key, _ = create_key(store, "fuzz", "admin")
        headers = {"Authorization": f"Bearer {key}"}
        app = create_app(ApiSettings(database_url=url, api_max_concurrent_studies_per_key=10**6), store)
        client = stack.enter_context(TestClient(app, raise_server_exceptions=False))
        fuzzer = fz.Fuzzer(client, store, headers)
        t0 = time.perf_counter()
        for req in fz.sweep():
            fuzzer.send(req)

        @hseed(seed)
        @settings(
            max_examples=examples, deadline=None, database=None, suppress_health_check=list(HealthCheck)
        )
        @given(req=fz.requests())
        def random_corruptions(req: Any) -> None:
            fuzzer.send(req)

        random_corruptions()
        sent_stateful, stateful_failures = fz.run_stateful(
            client, store, headers, max_examples=stateful, steps=8, reset=lambda: fz.reset_database(store)
        )
        seconds = time.perf_counter() - t0
    server_stateful = {f.split(":")[0] for f in stateful_failures if "rows changed" not in f}
    return {
        "requests": fuzzer.sent + sent_stateful,
        "failures": fuzzer.failures + stateful_failures,
        "server_errors": sorted(fuzzer.server_errors | {f"stateful {s}" for s in server_stateful}),
        "seconds": round(seconds, 1),
    }


def run_all(examples: int, stateful: int, seed: int) -> dict[str, dict[str, Any]]:
    from services.store.testing import postgres_available

    backends = ["sqlite"] + (["postgresql"] if postgres_available() else [])
    return {b: run_backend(b, examples, stateful, seed) for b in backends}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--examples", type=int, default=1000, help="random corruptions per backend")
    p.add_argument("--stateful", type=int, default=30, help="stateful scenarios per backend")
    p.add_argument("--seed", type=int, default=20_260_113)
    p.add_argument("--baseline", type=Path, help="a checkout of the code before the fixes")
    p.add_argument("--raw", action="store_true", help=argparse.SUPPRESS)  # subprocess: print JSON only
    args = p.parse_args()
    runs = run_all(args.examples, args.stateful, args.seed)
    if args.raw:
        print(json.dumps(runs))
        return
    found = sorted({e for r in runs.values() for e in r["server_errors"]})
    fixed: list[str] = []
    baseline: dict[str, Any] | None = None
    if args.baseline is not None:
        env = {**os.environ, "PYTHONPATH": str(args.baseline.resolve())}
        cmd = [sys.executable, str(Path(__file__).resolve()), "--raw", "--examples", str(args.examples),
               "--stateful", str(args.stateful), "--seed", str(args.seed)]  # fmt: skip
        out = subprocess.run(cmd, env=env, cwd=args.baseline, capture_output=True, text=True, check=True)
        baseline = json.loads(out.stdout.strip().splitlines()[-1])
        before = sorted({e for r in baseline.values() for e in r["server_errors"]})
        fixed = [e for e in before if e not in found]
    result = {
        "requests_fuzzed": {b: r["requests"] for b, r in runs.items()},
        "server_errors_found": len(found),
        "server_errors": found,
        "server_errors_fixed": fixed,
        "failures": {b: r["failures"] for b, r in runs.items()},
        "seconds": {b: r["seconds"] for b, r in runs.items()},
        "settings": {"examples": args.examples, "stateful": args.stateful, "seed": args.seed},
    }
    if baseline is not None:
        result["baseline"] = {
            "requests_fuzzed": {b: r["requests"] for b, r in baseline.items()},
            "failures": {b: len(r["failures"]) for b, r in baseline.items()},
        }
    for b, r in runs.items():
        print(f"{b:<10} {r['requests']:>6} requests fuzzed in {r['seconds']:>6.1f} s, "
              f"{len(r['failures'])} failures, {len(r['server_errors'])} server-error classes")  # fmt: skip
    print(f"server errors found now: {len(found)}; fixed since the baseline: {len(fixed)}")
    for e in fixed:
        print(f"  fixed: {e}")
    out_path = ROOT / "benchmarks" / "results" / "fuzz.json"
    out_path.parent.mkdir(parents=True, exist_ok=True)
    out_path.write_text(json.dumps(result, indent=2) + "\n")
    print(f"wrote {out_path}")


if __name__ == "__main__":
    main()
