"""Every bad argument of every sub-command: one line on stderr naming it, exit 2, nothing written.

Most cases run ``services.cli.main`` in this process (an argparse refusal returns 2 like any other,
handler errors return 2); a few run ``python -m services.cli`` as a real process, for what only a
fresh process shows (settings read from the environment, the module imports, the exit code the
shell sees).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from services.cli import main
from services.studies.testing import REPO, python_env

BIG = str(2**63)


@pytest.fixture(scope="module")
def files(tmp_path_factory: pytest.TempPathFactory) -> dict[str, str]:
    """Bad input files, and a migrated database with one controller and no study."""
    d = tmp_path_factory.mktemp("bad")
    (d / "bad.json").write_text("{bad")
    (d / "nan.json").write_text('{"gains": [NaN, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1]}')
    (d / "short.json").write_text("[1, 2, 3]")
    (d / "obj.json").write_text('{"nothing": 1}')
    (d / "wp_bad.json").write_text('[{"x": 0, "y": 0, "z": -5}]')
    (d / "wp_empty.json").write_text("[]")
    (d / "spec_typo.json").write_text(
        json.dumps(
            {"name": "x", "algorithm": "gwo", "settings": {"populaton": 5}, "budget": {"max_evaluations": 4}}
        )
    )
    (d / "dir.json").mkdir()
    url = f"sqlite:///{d / 'ok.db'}"
    assert main(["db", "upgrade", "--db", url]) == 0
    return {"dir": str(d), "db": url}


# (argv, the text the one line must contain). {d} is the files directory, {db} the database.
CASES: list[tuple[str, list[str], str]] = [
    # tune: seeds, counts, budgets, JSON, files, names, warm starts, databases
    ("tune", ["--seed", "-1"], "seed"),
    ("tune", ["--seed", str(2**32)], "seed"),
    ("tune", ["--seed", "x"], "--seed"),
    ("tune", ["--seed", BIG], "seed"),
    ("tune", ["--max-evals", "nan"], "--max-evals"),
    ("tune", ["--max-evals", BIG], "--max-evals: "),
    ("tune", ["--max-seconds", "nan"], "--max-seconds: "),
    ("tune", ["--max-seconds=-inf"], "--max-seconds: "),
    ("tune", ["--target-cost", "inf"], "target_cost"),
    ("tune", ["--batch-size", "0"], "--batch-size: "),
    ("tune", ["--workers", "-1"], "--workers"),
    ("tune", ["--workers", "0"], "--workers"),
    ("tune", ["--workers", "1e3"], "--workers"),
    ("tune", ["--chunk-size", "0"], "--chunk-size"),
    ("tune", ["--executor", "dask"], "--executor"),
    ("tune", ["--settings", "{bad"], "--settings"),
    ("tune", ["--settings", '{"population": NaN}'], "--settings"),
    ("tune", ["--settings", "[1]"], "settings"),
    ("tune", ["--settings", "{d}/dir.json"], "--settings"),
    ("tune", ["--settings", '{"populaton": 5}'], "settings"),
    ("tune", ["--spec", "{d}/missing.json"], "--spec"),
    ("tune", ["--spec", "{d}/dir.json"], "--spec"),
    ("tune", ["--spec", "{d}/bad.json"], "--spec"),
    ("tune", ["--spec", "{d}/spec_typo.json"], "settings"),
    ("tune", ["--mission", "{d}/missing.json"], "--mission"),
    ("tune", ["--mission", "{d}/bad.json"], "--mission"),
    ("tune", ["--mission", "{d}/obj.json"], "--mission"),
    ("tune", ["--mission", "{d}/wp_bad.json"], "mission"),
    ("tune", ["--mission", "{d}/wp_empty.json"], "mission"),
    ("tune", ["--mission", "{d}"], "--mission"),
    ("tune", ["--mission", "a\x00b"], "--mission"),
    ("tune", ["--name", "a\x00b"], "--name"),
    ("tune", ["--name", "x" * 201], "--name"),
    ("tune", ["--name", " "], "--name"),
    ("tune", ["--algorithm", "adam"], "algorithm"),
    ("tune", ["--warm-start", f"controller:{BIG}"], "--warm-start"),
    ("tune", ["--warm-start", "1,2,x"], "--warm-start"),
    ("tune", ["--turbulence-settings", '{"w20_knots": -1}'], "--turbulence-settings: w20_knots: "),
    ("tune", ["--turbulence-settings", '{"no_such": 1}'], "--turbulence-settings: no_such: "),
    ("tune", ["--cost-weights", '{"nois": 1}'], "--cost-weights: nois: "),
    ("tune", ["--cost-weights", '{"noise": 1e999}'], "--cost-weights: noise: "),
    ("tune", ["--seeding", "random"], "--seeding"),
    ("tune", ["--db", "foo://"], "--db"),
    ("tune", ["--db", "sqlite:///{d}/missing/dir/x.db"], "--db"),
    ("tune", ["--db", "sqlite:///{d}"], "--db"),
    ("tune", ["--db", "postgresql://127.0.0.1:1/test", "--max-evals", "2"], "cannot reach the database"),
    # evaluate
    ("evaluate", ["--seed", "-1"], "--seed"),
    ("evaluate", ["--seed", str(2**32)], "--seed"),
    ("evaluate", ["--rotor-model", "nope"], "--rotor-model"),
    ("evaluate", ["--gains", "manaul"], "--gains"),
    ("evaluate", ["--gains", "[1, 2]"], "--gains"),
    ("evaluate", ["--gains", "[NaN,1,1,1,1,1,1,1,1,1,1,1,1,1,1]"], "--gains"),
    ("evaluate", ["--gains", "[1,1,1,1,1,1,1,1,1,1,1,1,1,1,-1]"], "--gains"),
    ("evaluate", ["--gains", "[" * 100_000], "--gains"),
    ("evaluate", ["--gains", "{d}/nan.json"], "--gains"),
    ("evaluate", ["--gains", "{d}/short.json"], "--gains"),
    ("evaluate", ["--gains", "{d}/bad.json"], "--gains"),
    ("evaluate", ["--gains", "{d}/dir.json"], "--gains"),
    ("evaluate", ["--gains", "{d}/missing.json"], "--gains"),
    ("evaluate", ["--gains", "controller:99", "--db", "{db}"], "--gains"),
    ("evaluate", ["--mission", "atlantis"], "mission"),
    ("evaluate", ["--mission", "{d}/wp_bad.json"], "mission"),
    ("evaluate", ["--turbulence-settings", "{bad"], "--turbulence-settings"),
    ("evaluate", ["--turbulence-settings", '{"enabled": true}'], "--turbulence-settings: enabled: "),
    ("evaluate", ["--cost-weights", "{d}/missing.json"], "--cost-weights"),
    ("evaluate", ["--trial", "best"], "--trial"),
    ("evaluate", ["--trial", "-1"], "--trial"),
    ("evaluate", ["--scenario-of", "7"], "--scenario-of"),
    ("evaluate", ["--scenario-of", f"study:{BIG}"], "--scenario-of"),
    ("evaluate", ["--scenario-of", "study:999", "--db", "{db}"], "study 999 not found"),
    ("evaluate", ["--scenario-of", "study:1", "--mission", "unseen_test", "--db", "{db}"], "--scenario-of"),
    # studies
    ("studies", ["show", BIG, "--db", "{db}"], "study_id"),
    ("studies", ["show", "-1", "--db", "{db}"], "study_id"),
    ("studies", ["pause", "x", "--db", "{db}"], "study_id"),
    ("studies", ["show", "999", "--db", "{db}"], "study 999 not found"),
    ("studies", ["list", "--status", "bogus", "--db", "{db}"], "--status"),
    ("studies", ["list", "--limit", "0", "--db", "{db}"], "--limit"),
    ("studies", ["list", "--db", "sqlite:///{d}/missing/dir/x.db"], "--db"),
    ("studies", ["list", "--db", "postgresql://127.0.0.1:1/test"], "cannot reach the database"),
    ("studies", ["list", "--db", "postgresql://127.0.0.1:99999/test"], "cannot reach the database"),
    ("studies", [], "the following arguments are required"),
    # db
    ("db", ["upgrade", "--revision", "nope", "--db", "sqlite:///{d}/never.db"], "--revision"),
    ("db", ["upgrade", "--db", "sqlite:///{d}/missing/dir/x.db"], "--db"),
    ("db", ["current", "--db", "foo://"], "--db"),
    ("db", ["current", "--db", "postgresql://127.0.0.1:1/test"], "cannot reach the database"),
    # apikey
    ("apikey", ["--db", "{db}", "create", "--name", "a\x00b"], "--name"),
    ("apikey", ["--db", "{db}", "create", "--name", "x" * 101], "--name"),
    ("apikey", ["--db", "{db}", "create", "--name", "x", "--scopes", "root"], "scopes"),
    ("apikey", ["--db", "{db}", "revoke", BIG], "no API key"),
    ("apikey", ["--db", "sqlite:///{d}/missing/dir/x.db", "list"], "--db"),
    # baseline, scheduler, serve, worker (refused before anything starts)
    ("baseline", ["ziegler-nichols", "--bisections", "-1"], "--bisections"),
    ("baseline", ["ziegler-nichols", "--hold", "both"], "--hold"),
    ("scheduler", ["--workers", "-1", "--db", "{db}"], "--workers"),
    ("scheduler", ["--max-runtime", "nan", "--db", "{db}"], "--max-runtime"),
    ("scheduler", ["--max-runtime", "-1", "--db", "{db}"], "--max-runtime"),
    ("scheduler", ["--study", BIG, "--db", "{db}"], "--study"),
    ("scheduler", ["--log-level", "loud", "--db", "{db}"], "--log-level"),
    ("scheduler", ["--broker", "nope", "--db", "{db}"], "--broker"),
    ("scheduler", ["--db", "sqlite:///{d}/missing/dir/x.db"], "--db"),
    ("serve", ["--port", "70000"], "--port"),
    ("serve", ["--port", "-1"], "--port"),
    ("serve", ["--workers", "-1"], "--workers"),
    ("serve", ["--log-level", "loud"], "--log-level"),
    ("serve", ["--host", "a\x00b"], "--host"),
    ("serve", ["--db", "sqlite:///{d}/missing/dir/x.db"], "--db"),
    ("serve", ["--db", "postgresql://127.0.0.1:1/test"], "cannot reach the database"),
    ("worker", ["--concurrency", "-1"], "--concurrency"),
    ("worker", ["--max-runtime", "inf"], "--max-runtime"),
    ("worker", ["--broker", "nope"], "--broker"),
    ("worker", ["--log-level", "loud"], "--log-level"),
    ("nosuch", [], "invalid choice"),
]


def _fill(args: list[str], files: dict[str, str]) -> list[str]:
    return [a.replace("{d}", files["dir"]).replace("{db}", files["db"]) for a in args]


@pytest.mark.parametrize(
    ("command", "args", "needle"), CASES, ids=[f"{c}-{i}" for i, (c, *_) in enumerate(CASES)]
)
def test_bad_argument_is_one_line_and_exit_2(files, capsys, command, args, needle) -> None:  # type: ignore[no-untyped-def]
    argv = [command, *_fill(args, files)]
    if command == "tune" and "--db" not in args:
        argv += ["--db", f"sqlite:///{files['dir']}/tune.db"]
    code = main(argv)
    captured = capsys.readouterr()
    err = captured.err.strip()
    assert code == 2, (argv, captured)
    assert len(err.splitlines()) == 1 and needle in err, err
    assert "Traceback" not in captured.err + captured.out
    # A refused tune creates no database file, so no study either.
    assert not Path(f"{files['dir']}/tune.db").exists()


def test_no_study_is_written_by_a_refused_tune(files, capsys) -> None:  # type: ignore[no-untyped-def]
    """A settings typo on an existing database: refused before the write, no failed study left."""
    db = files["db"]
    assert main(["tune", "--db", db, "--algorithm", "gwo", "--settings", '{"populaton": 5}']) == 2
    assert "settings" in capsys.readouterr().err
    assert main(["studies", "list", "--db", db, "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["count"] == 0


def _run(args: list[str], **env: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "services.cli", *args],
        cwd=REPO,
        env=python_env(PYTHONPATH=str(REPO), **env),
        capture_output=True,
        text=True,
        timeout=120,
    )


@pytest.mark.parametrize(
    ("args", "env", "needle"),
    [
        (["db", "upgrade", "--db", "sqlite:///missing/dir/x.db"], {}, "--db"),
        (["db", "upgrade", "--revision", "nope", "--db", "sqlite:///{d}/sub.db"], {}, "--revision"),
        (["tune", "--seed", "-1", "--db", "sqlite:///{d}/sub.db"], {}, "seed"),
        (["evaluate", "--rotor-model", "nope"], {}, "--rotor-model"),
        (["studies", "list"], {"HUSHTUNE_DATABASE_URL": "foo://"}, "HUSHTUNE_DATABASE_URL"),
        (["studies", "list"], {"HUSHTUNE_DATABASE_URL": "sqlite:///missing/dir/x.db"}, "directory"),
        (["serve"], {"HUSHTUNE_PORT": "http"}, "HUSHTUNE_PORT"),
        (["scheduler", "--workers", "-1"], {}, "--workers"),
    ],
)
def test_real_process_bad_arguments(files, args, env, needle) -> None:  # type: ignore[no-untyped-def]
    proc = _run(_fill(args, files), **env)
    assert proc.returncode == 2, proc
    assert len(proc.stderr.strip().splitlines()) == 1 and needle in proc.stderr, proc.stderr
    assert "Traceback" not in proc.stderr + proc.stdout
    assert not os.path.exists(f"{files['dir']}/sub.db")
