"""``hushtune evaluate`` (services/cli/evaluate.py): runs the real simulator, clear one-line errors."""

from __future__ import annotations

import json

import pytest

from services.cli import main


def test_evaluate_json_named_gains(rotor_model: str, capsys: pytest.CaptureFixture[str]) -> None:
    rc = main(["evaluate", "--gains", "manual", "--mission", "unseen_test", "--rotor-model", rotor_model,
               "--json"])
    assert rc == 0
    out = json.loads(capsys.readouterr().out)
    assert out["abort_reason"] is None and out["metrics"]["waypoints_reached"] == 8
    assert out["cost"] == pytest.approx(sum(out["terms"].values()))


def test_evaluate_table_with_list_gains_and_mission_file(rotor_model: str, tmp_path,
                                                         capsys: pytest.CaptureFixture[str]) -> None:
    mission = tmp_path / "m.json"
    mission.write_text(json.dumps({"waypoints": [{"x": 0, "y": 0, "z": 5}, {"x": 5, "y": 0, "z": 5}]}))
    gains = "[0.7,0.01,0.09, 0.7,0,0.1, 20,1,0.2, 1,0.01,0.01, 150,10,1]"
    rc = main(["evaluate", "--gains", gains, "--mission", str(mission), "--rotor-model", rotor_model,
               "--turbulence", "--seed", "3"])
    assert rc == 0
    out = capsys.readouterr().out
    assert "total cost" in out and "mission time" in out and "waypoints reached      2 / 2" in out


@pytest.mark.parametrize(("argv", "message"), [
    (["--gains", "[1, 2]"], "--gains"),
    (["--gains", "no-such-set"], "--gains"),
    (["--mission", "nowhere"], "--mission"),
    (["--seed", "-1"], "--seed"),
])
def test_evaluate_user_errors_are_one_line(argv: list[str], message: str,
                                           capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["evaluate", *argv]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1 and "Traceback" not in err


def test_evaluate_bad_mission_file_names_the_field(tmp_path, capsys: pytest.CaptureFixture[str]) -> None:
    mission = tmp_path / "bad.json"
    mission.write_text(json.dumps([{"x": 0, "y": 0, "z": -3}]))
    assert main(["evaluate", "--mission", str(mission)]) == 2
    err = capsys.readouterr().err
    assert "--mission: waypoints[0]" in err and "z must be >= 0" in err
