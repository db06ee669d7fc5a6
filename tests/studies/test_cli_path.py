"""The CLI between commands: `tune --resume ID`, a failed study's reason, what `studies resume` says,
and a command whose stdout reader goes away (`| head`)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

from sqlalchemy import select

from services.cli import BROKEN_PIPE_EXIT, main
from services.executors.local import LocalExecutor
from services.store import Store
from services.store.models import Study, Trial
from services.studies.scheduler import Scheduler
from services.studies.service import create_study
from services.studies.testing import REPO, python_env, short_spec

N = 24


def _sequence(store: Store, sid: int) -> list[tuple]:
    with store.transaction() as s:
        rows = s.scalars(select(Trial).where(Trial.study_id == sid).order_by(Trial.number))
        return [(t.number, t.status, t.gains, t.cost) for t in rows]


def _status(store: Store, sid: int) -> tuple[str, int]:
    with store.transaction() as s:
        study = s.get(Study, sid)
        assert study is not None
        return study.status, study.n_done


def test_tune_resume_finishes_a_paused_study_as_an_uninterrupted_run_would(  # type: ignore[no-untyped-def]
    sqlite_url: str, sqlite_store: Store, local_pool: LocalExecutor, capsys
) -> None:
    with sqlite_store.transaction(write=True) as s:
        ref = create_study(s, short_spec("ref", "gwo", n=N)).id
        victim = create_study(s, short_spec("victim", "gwo", n=N)).id
    assert Scheduler(sqlite_store, local_pool).drive(ref) == "completed"

    # Paused mid-way the way `tune` is on Ctrl-C: the scheduler stops and pauses it after a generation.
    sched = Scheduler(sqlite_store, local_pool, pause_on_stop=True)
    sched.on_progress = lambda p: sched.stop() if p.n_done >= 8 else None
    sched.drive(victim)
    status, done = _status(sqlite_store, victim)
    assert status == "paused" and 8 <= done < N

    assert main(["studies", "resume", str(victim), "--db", sqlite_url]) == 0
    said = capsys.readouterr().out
    assert f"study {victim}: queued" in said and f"hushtune tune --resume {victim} --db {sqlite_url}" in said

    code = main(["tune", "--resume", str(victim), "--db", sqlite_url, "--workers", "1", "--json"])
    result = json.loads(capsys.readouterr().out)
    assert code == 0 and result["study_id"] == victim and result["status"] == "completed"
    assert result["evaluations"] == N and result["error"] is None
    a, b = _sequence(sqlite_store, ref), _sequence(sqlite_store, victim)
    assert [t[0] for t in b] == list(range(N)) and a == b
    with sqlite_store.transaction() as s:
        assert s.scalar(select(Study.id).where(Study.id.not_in((ref, victim)))) is None  # no new study


def test_tune_resume_refuses_in_one_line(sqlite_url: str, sqlite_store: Store, capsys, tmp_path) -> None:  # type: ignore[no-untyped-def]
    with sqlite_store.transaction(write=True) as s:
        sid = create_study(s, short_spec("done", "random", n=2)).id
        s.get(Study, sid).status = "completed"  # type: ignore[union-attr]
    missing = tmp_path / "nowhere.db"
    for args, needle in (
        (["--resume", "999"], "study 999 not found"),
        (["--resume", str(sid)], f"--resume: study {sid} is completed"),
        (["--resume", str(sid), "--max-evals", "5", "--turbulence"], "drop --max-evals, --turbulence"),
        (["--resume", str(sid), "--algorithm", "pso"], "drop --algorithm"),
        (["--resume", "1", "--db", f"sqlite:///{missing}"], "does not exist"),
    ):
        assert main(["tune", "--db", sqlite_url, *args]) == 2, args
        err = capsys.readouterr().err.strip()
        assert needle in err and len(err.splitlines()) == 1, (args, err)
    # A distributed API reads an existing schema only: no empty file is left behind either.
    assert main(["serve", "--mode", "distributed", "--db", f"sqlite:///{missing}"]) == 2
    assert "does not exist" in capsys.readouterr().err
    assert not missing.exists()


def test_a_failed_study_shows_its_stored_reason(sqlite_url: str, sqlite_store: Store, capsys) -> None:  # type: ignore[no-untyped-def]
    with sqlite_store.transaction(write=True) as s:
        sid = create_study(s, short_spec("bad", "pso", n=6, batch=3)).id
        row = s.get(Study, sid)
        assert row is not None
        # Submission refuses such settings; a row stored before that check fails when it first runs.
        row.spec = {**row.spec, "settings": {"inertia": 5.0}}
    assert main(["tune", "--resume", str(sid), "--db", sqlite_url, "--no-progress"]) == 1
    out = capsys.readouterr().out
    assert f"study {sid} 'bad': failed" in out and "cannot start" in out and "inertia" in out
    with sqlite_store.transaction() as s:
        stored = s.get(Study, sid).error  # type: ignore[union-attr]
    assert stored and "inertia" in stored

    assert main(["studies", "show", str(sid), "--db", sqlite_url, "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["error"] == stored
    assert main(["studies", "list", "--db", sqlite_url, "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["data"][0]["error"] == stored
    assert main(["studies", "show", str(sid), "--db", sqlite_url]) == 0
    status_line = next(ln for ln in capsys.readouterr().out.splitlines() if ln.strip().startswith("status:"))
    assert "failed" in status_line and "inertia" in status_line and "None" not in status_line
    assert main(["studies", "list", "--db", sqlite_url]) == 0
    listed = capsys.readouterr().out.splitlines()
    assert len(listed) == 2 and "inertia" in listed[1]


def test_a_reader_closing_the_pipe_early_ends_the_command_quietly(
    sqlite_url: str, sqlite_store: Store
) -> None:
    spec = short_spec("many", "random", n=2)
    with sqlite_store.transaction(write=True) as s:
        for i in range(400):  # about 200 KiB of JSON: more than a pipe holds, so the writer must block
            create_study(s, {**spec, "name": f"many-{i}"})
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "services.cli",
            "studies",
            "list",
            "--limit",
            "1000",
            "--json",
            "--db",
            sqlite_url,
        ],
        cwd=REPO,
        env=python_env(),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )
    assert proc.stdout is not None and proc.stderr is not None
    assert proc.stdout.readline().strip() == b"{"
    proc.stdout.close()  # like `| head -1`
    err = proc.stderr.read().decode()
    assert proc.wait(timeout=60) == BROKEN_PIPE_EXIT, err
    assert err == "", err  # no traceback, no "Exception ignored" from the interpreter's last flush


def test_the_demo_uses_the_default_database(tmp_path: Path) -> None:
    """`hushtune demo` writes where `studies list` reads by default and says what to run next."""
    env = python_env(HUSHTUNE_DEMO_EVALS="4", PYTHONPATH=str(REPO))
    env.pop("HUSHTUNE_DATABASE_URL", None)  # the built-in default, ./hushtune.db
    cli = [sys.executable, "-m", "services.cli"]
    out = subprocess.run([*cli, "demo"], cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-2000:]
    for line in ("hushtune studies list", "hushtune studies show 1", "--scenario-of study:1 --trial best"):
        assert line in out.stdout, out.stdout
    assert "http://127.0.0.1:8000/dashboard" in out.stdout
    assert sorted(p.name for p in tmp_path.glob("*.db")) == ["hushtune.db"]

    def listed() -> list[tuple[int, str, str]]:
        out = subprocess.run(
            [*cli, "studies", "list", "--json"],
            cwd=tmp_path,
            env=env,
            capture_output=True,
            text=True,
            timeout=60,
        )
        return [(d["id"], d["name"], d["status"]) for d in json.loads(out.stdout)["data"]]

    assert listed() == [(1, "demo-gwo", "completed")]
    again = subprocess.run([*cli, "demo"], cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300)
    assert again.returncode == 0 and "hushtune studies show 2" in again.stdout, again.stderr[-2000:]
    assert listed() == [(2, "demo-gwo-2", "completed"), (1, "demo-gwo", "completed")]  # a new study
