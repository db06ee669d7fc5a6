"""`hushtune apikey create|list|revoke` against a real database."""

from __future__ import annotations

import json

import pytest

from services import keys as keylib
from services.cli import main


def test_create_list_revoke(db_url: str, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["apikey", "--db", db_url, "create", "--name", "ci", "--scopes", "read,write", "--json"]) == 0
    made = json.loads(capsys.readouterr().out)
    assert keylib.parse_prefix(made["key"]) == made["prefix"] and made["scopes"] == ["read", "write"]
    assert main(["apikey", "--db", db_url, "list", "--json"]) == 0
    listed = json.loads(capsys.readouterr().out)
    assert [(k["name"], k["revoked"]) for k in listed] == [("ci", False)]
    assert made["key"] not in json.dumps(listed)  # the key is shown once, never listed
    assert main(["apikey", "revoke", made["prefix"], "--db", db_url]) == 0
    capsys.readouterr()
    assert main(["apikey", "--db", db_url, "list", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)[0]["revoked"] is True


def test_user_errors_are_one_line(db_url: str, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["apikey", "--db", db_url, "create", "--name", "x", "--scopes", "read,root"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "scopes" in err and "Traceback" not in err
    assert main(["apikey", "--db", db_url, "revoke", "nobody"]) == 2
    assert "no API key" in capsys.readouterr().err
