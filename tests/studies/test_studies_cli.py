"""The CLI: db upgrade/current, studies list|show|pause|resume|cancel, and one-line errors."""

from __future__ import annotations

import json

import pytest

from services.cli import main
from services.studies.service import create_study
from services.studies.testing import short_spec


def _json(capsys: pytest.CaptureFixture[str]) -> dict:
    return json.loads(capsys.readouterr().out)


def test_db_upgrade_then_studies_commands(tmp_path, capsys: pytest.CaptureFixture[str]) -> None:  # type: ignore[no-untyped-def]
    url = f"sqlite:///{tmp_path / 'cli.db'}"
    assert main(["studies", "list", "--db", url]) == 2
    assert "hushtune db upgrade" in capsys.readouterr().err
    assert main(["db", "upgrade", "--db", url]) == 0
    assert main(["db", "current", "--db", url, "--json"]) == 0
    cur = json.loads(capsys.readouterr().out.splitlines()[-1])
    assert cur["up_to_date"] is True

    from services.store import open_store

    store = open_store(url)
    with store.transaction(write=True) as s:
        sid = create_study(s, short_spec("cli", "random", n=4)).id
    assert main(["studies", "list", "--db", url, "--json"]) == 0
    listing = _json(capsys)
    assert listing["count"] == 1 and listing["data"][0]["status"] == "queued"
    for action, status in (
        ("pause", "paused"),
        ("pause", "paused"),
        ("resume", "queued"),
        ("cancel", "cancelled"),
    ):
        assert main(["studies", action, str(sid), "--db", url, "--json"]) == 0
        assert _json(capsys)["status"] == status
    assert main(["studies", "resume", str(sid), "--db", url]) == 2
    assert "only paused studies resume" in capsys.readouterr().err
    assert main(["studies", "show", "999", "--db", url]) == 2
    assert "study 999 not found" in capsys.readouterr().err
    assert main(["studies", "show", str(sid), "--db", url, "--json"]) == 0
    assert _json(capsys)["spec"]["name"] == "cli"


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["--algorithm", "adam"], "unknown algorithm"),
        (["--max-evals", "0"], "--max-evals: "),
        (["--warm-start", "1,2,3"], "--warm-start: "),
        (["--mission", "atlantis"], "--mission: unknown mission"),
        # Raised while the study is created (resolution, optimizer check): the same FieldError line.
        (["--warm-start", "controller:nope"], "--warm-start: controller: no controller"),
        (["--warm-start", "ziegler-nichols", "--max-evals", "0"], "--max-evals: "),
        (["--settings", '{"no_such_setting": 1}'], "--settings: "),
    ],
)
def test_tune_rejects_bad_input_in_one_line(tmp_path, capsys, args, needle) -> None:  # type: ignore[no-untyped-def]
    url = f"sqlite:///{tmp_path / 'bad.db'}"
    assert main(["tune", "--db", url, *args]) == 2
    err = capsys.readouterr().err.strip()
    assert needle in err and len(err.splitlines()) == 1 and "Traceback" not in err
