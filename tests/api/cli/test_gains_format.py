"""One gains format and one mission format, accepted by every command and endpoint (issue 17).

Gains: ``{name: value}`` over ``GAIN_NAMES`` or 15 numbers in that order; ``evaluate --gains`` and
``tune --warm-start`` also take named sets, ``controller:ID``, ``study:ID`` (its best), a file
(gains or the whole JSON a command printed) and ``-`` (stdin). Missions: the waypoint object list
or ``{"waypoints": [...]}`` (``examples/mission.json``). The truths are independent of the code
under test: the gain vector we wrote, and ``sim.engine.evaluate`` flying it in this process.
"""

from __future__ import annotations

import io
import json
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from fastapi.testclient import TestClient

from hushtune.names import GAIN_NAMES
from services.catalog import create_controller
from services.cli import build_parser, main
from services.cli.tune import build_spec
from services.executors.local import LocalExecutor
from services.store import Store
from services.store.queries import best_trial
from services.studies.resolve import resolve_warm_start
from services.studies.scheduler import Scheduler
from services.studies.service import create_study
from services.studies.testing import HOP, REPO, python_env, short_spec
from sim.gains import named_gains
from tests.api.conftest import MINIMAL_SPEC, Keys

API = "/api/v1"
EXAMPLE = REPO / "examples" / "mission.json"
# A gain set no named set equals (so a test cannot pass by falling back to the manual gains).
G = [round(float(v) * 1.03 + 0.001 * i, 6) for i, v in enumerate(named_gains("manual"))]
NAMED = dict(zip(GAIN_NAMES, G, strict=True))


def _flown(gains: list[float], mission: Any) -> float:
    """The cost of ``gains`` on ``mission`` (seed 0, no turbulence), flown here."""
    from sim.engine import evaluate
    from sim.missions import Mission, load_mission
    from sim.params import Scenario

    m = load_mission(mission) if isinstance(mission, str) else Mission.from_waypoints(mission, name="custom")
    return float(evaluate(np.asarray([gains]), Scenario(mission=m), np.asarray([0]))[0].cost)


def _write(tmp_path: Path, name: str, data: Any) -> str:
    path = tmp_path / name
    path.write_text(json.dumps(data))
    return str(path)


@pytest.fixture
def hop_file(tmp_path: Path) -> str:
    return _write(tmp_path, "hop.json", {"waypoints": HOP})


@pytest.fixture
def study_with_best(sqlite_store: Store, local_pool: LocalExecutor) -> int:
    """A finished study warm-started from G: trial 0 (the warm start) is among its trials."""
    spec = short_spec("gains-src", "random", n=2, batch=2, mission=HOP, warm_start=G)
    with sqlite_store.transaction(write=True) as s:
        sid = create_study(s, spec).id
    assert Scheduler(sqlite_store, local_pool).drive(sid) == "completed"
    return sid


# --- the pipe, with real processes ------------------------------------------------------------


@pytest.mark.slow
def test_tune_json_pipes_into_evaluate_on_an_unseen_mission(tmp_path: Path) -> None:
    """``hushtune tune ... --json | hushtune evaluate --gains - --mission unseen_test`` flies tune's best."""
    env = python_env(PYTHONPATH=str(REPO))
    db = f"sqlite:///{tmp_path / 'pipe.db'}"
    tune = [
        sys.executable,
        "-m",
        "services.cli",
        "tune",
        "--algorithm",
        "random",
        "--max-evals",
        "1",
        "--batch-size",
        "1",
        "--workers",
        "1",
        "--warm-start",
        "manual-damped",
        "--mission",
        str(EXAMPLE),
        "--db",
        db,
        "--json",
    ]
    evaluate = [
        sys.executable,
        "-m",
        "services.cli",
        "evaluate",
        "--gains",
        "-",
        "--mission",
        "unseen_test",
        "--json",
    ]
    first = subprocess.Popen(tune, stdout=subprocess.PIPE, env=env, cwd=tmp_path)
    second = subprocess.run(
        evaluate, stdin=first.stdout, capture_output=True, env=env, cwd=tmp_path, timeout=300
    )
    assert first.stdout is not None
    first.stdout.close()
    assert first.wait(timeout=300) == 0
    assert second.returncode == 0, second.stderr.decode()
    out = json.loads(second.stdout)
    damped = [float(v) for v in named_gains("manual-damped")]
    assert damped != [float(v) for v in named_gains("manual")]  # evaluate's default would not pass
    assert out["gains"] == dict(zip(GAIN_NAMES, damped, strict=True))
    assert out["mission"] == "unseen_test"
    assert out["cost"] == pytest.approx(_flown(damped, "unseen_test"), rel=1e-12)


# --- evaluate --gains and tune --warm-start: every form -------------------------------------


def _forms(tmp_path: Path) -> dict[str, tuple[str, str | None]]:
    """Each way of writing G: (argument, stdin text or None)."""
    return {
        "inline object": (json.dumps(NAMED), None),
        "inline list": (json.dumps(G), None),
        "comma list": (",".join(map(str, G)), None),
        "file object": (_write(tmp_path, "o.json", NAMED), None),
        "file list": (_write(tmp_path, "l.json", G), None),
        "file of gains key": (_write(tmp_path, "g.json", {"gains": G}), None),
        "tune --json": (
            _write(tmp_path, "t.json", {"study_id": 1, "best_gains": NAMED, "best_cost": 1.0}),
            None,
        ),
        "studies show --json": (
            _write(tmp_path, "s.json", {"id": 1, "best": {"number": 0, "gains": NAMED}}),
            None,
        ),
        "evaluate --json": (_write(tmp_path, "e.json", {"mission": "x", "gains": NAMED, "cost": 3.0}), None),
        "stdin object": ("-", json.dumps(NAMED)),
        "stdin tune --json": ("-", json.dumps({"best_gains": NAMED, "status": "completed"})),
    }


FORMS = [
    "inline object",
    "inline list",
    "comma list",
    "file object",
    "file list",
    "file of gains key",
    "tune --json",
    "studies show --json",
    "evaluate --json",
    "stdin object",
    "stdin tune --json",
]


@pytest.mark.parametrize("form", FORMS)
def test_evaluate_takes_every_gains_form(
    form: str,
    tmp_path: Path,
    hop_file: str,
    capsys: pytest.CaptureFixture[str],
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    arg, stdin = _forms(tmp_path)[form]
    if stdin is not None:
        monkeypatch.setattr(sys, "stdin", io.StringIO(stdin))
    assert main(["evaluate", "--gains", arg, "--mission", hop_file, "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["gains"] == NAMED
    assert out["cost"] == pytest.approx(_flown(G, HOP), rel=1e-12)


@pytest.mark.parametrize("form", FORMS)
def test_tune_warm_start_takes_every_gains_form(
    form: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    arg, stdin = _forms(tmp_path)[form]
    if stdin is not None:
        monkeypatch.setattr(sys, "stdin", io.StringIO(stdin))
    args = build_parser().parse_args(["tune", "--warm-start", arg, "--max-evals", "3"])
    assert resolve_warm_start(build_spec(args)) == G


def test_stored_sources_controller_and_study(
    sqlite_url: str,
    sqlite_store: Store,
    study_with_best: int,
    hop_file: str,
    capsys: pytest.CaptureFixture[str],
) -> None:
    """``controller:ID``, ``controller:NAME`` and ``study:ID`` (its best trial) in both commands."""
    with sqlite_store.transaction(write=True) as s:
        cid = create_controller(s, name="mine", description="", gains=G, owner_key_id=None).id
        best = [float(g) for g in best_trial(s, study_with_best).gains]
    for ref, want in ((f"controller:{cid}", G), ("controller:mine", G), (f"study:{study_with_best}", best)):
        assert main(["evaluate", "--gains", ref, "--mission", hop_file, "--db", sqlite_url, "--json"]) == 0
        assert json.loads(capsys.readouterr().out)["gains"] == dict(zip(GAIN_NAMES, want, strict=True))
    args = build_parser().parse_args(
        ["tune", "--warm-start", f"study:{study_with_best}", "--db", sqlite_url, "--max-evals", "3"]
    )
    assert build_spec(args).warm_start == best


@pytest.mark.parametrize(
    ("arg", "says"),
    [
        ('{"kp_pos": 1}', "--gains: missing gain(s) ki_pos"),
        (json.dumps({**NAMED, "kp_x": 1.0}), "--gains: unknown gain(s) 'kp_x'"),
        (json.dumps([1.0] * 14), "--gains: need 15 numbers"),
        (json.dumps({**NAMED, "kd_att": -1.0}), "--gains: kd_att: must be a finite number"),
        ("1,2,three", "--gains: gains must be 15 comma-separated numbers"),
        ("no_such_set", "--gains: 'no_such_set' is not one of: manual"),
        ("study:0", "--gains: study:ID needs an id"),
        ("-", "--gains: stdin is empty"),
    ],
)
def test_bad_gains_are_one_line_naming_the_option(
    arg: str, says: str, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(sys, "stdin", io.StringIO(""))
    assert main(["evaluate", "--gains", arg, "--mission", "unseen_test"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and says in err, err
    assert main(["tune", "--warm-start", arg, "--max-evals", "3"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and says.replace("--gains", "--warm-start") in err, err


def test_a_study_without_a_best_is_refused(
    sqlite_url: str, sqlite_store: Store, capsys: pytest.CaptureFixture[str]
) -> None:
    with sqlite_store.transaction(write=True) as s:
        sid = create_study(s, short_spec("nothing-yet", n=2, batch=2, mission=HOP)).id
    assert main(["evaluate", "--gains", f"study:{sid}", "--db", sqlite_url]) == 2
    assert f"--gains: study {sid} has no best trial yet (queued)" in capsys.readouterr().err


def test_printed_gains_are_the_object_form(
    sqlite_url: str, study_with_best: int, hop_file: str, capsys: pytest.CaptureFixture[str]
) -> None:
    """``studies show`` (JSON and text) and ``evaluate`` text print {name: value}, which ``--gains`` takes."""
    assert main(["studies", "show", str(study_with_best), "--db", sqlite_url, "--json"]) == 0
    shown = json.loads(capsys.readouterr().out)
    assert list(shown["best"]["gains"]) == list(GAIN_NAMES)
    assert main(["studies", "show", str(study_with_best), "--db", sqlite_url]) == 0
    line = next(x for x in capsys.readouterr().out.splitlines() if "best gains" in x)
    assert json.loads(line.split(":", 1)[1]) == shown["best"]["gains"]
    assert main(["evaluate", "--gains", line.split(":", 1)[1].strip(), "--mission", hop_file]) == 0
    line = next(x for x in capsys.readouterr().out.splitlines() if x.startswith("gains "))
    assert json.loads(line.removeprefix("gains ")) == shown["best"]["gains"]


# --- missions: the CLI ------------------------------------------------------------------------


@pytest.mark.parametrize("form", ["object list", "waypoints object", "example file", "triples"])
def test_evaluate_and_tune_take_every_mission_form(
    form: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    example = json.loads(EXAMPLE.read_text())
    data, want = {
        "object list": (HOP, HOP),
        "waypoints object": ({"waypoints": HOP}, HOP),
        "example file": (example, example["waypoints"]),
        "triples": ([[w["x"], w["y"], w["z"]] for w in HOP], HOP),
    }[form]
    path = _write(tmp_path, "m.json", data)
    assert main(["evaluate", "--mission", path, "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["cost"] == pytest.approx(
        _flown(named_gains("manual").tolist(), want)
    )
    spec = build_spec(build_parser().parse_args(["tune", "--mission", path, "--max-evals", "3"]))
    assert [w.model_dump(exclude_none=True) for w in spec.mission] == want


@pytest.mark.parametrize(
    ("data", "says"),
    [
        ({"wp": HOP}, 'or {"waypoints": [...]}'),
        ([{"x": 0, "y": 0, "z": -5}], "--mission: waypoints[0]: z must be >= 0"),
    ],
)
def test_bad_mission_files_are_one_line(
    data: Any, says: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = _write(tmp_path, "bad.json", data)
    for argv in (["evaluate", "--mission", path], ["tune", "--mission", path, "--max-evals", "3"]):
        assert main(argv) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and says in err, err


# --- the API ----------------------------------------------------------------------------------


@pytest.mark.parametrize("warm_start", [NAMED, G], ids=["object", "list"])
@pytest.mark.parametrize("mission", ["list", "waypoints object"])
def test_post_studies_takes_both_gains_and_mission_forms(
    client: TestClient, keys: Keys, store: Store, warm_start: Any, mission: str
) -> None:
    body = {
        **MINIMAL_SPEC,
        "warm_start": warm_start,
        "mission": HOP if mission == "list" else {"waypoints": HOP},
    }
    r = client.post(f"{API}/studies", json=body, headers=keys.owner)
    assert r.status_code == 201, r.text
    from services.store.queries import get_study

    with store.transaction() as s:
        row = get_study(s, r.json()["id"])
        assert row is not None and row.warm_start_gains == G
        wps = row.scenario["mission"]["waypoints"]
    assert [(w["x"], w["y"], w["z"]) for w in wps] == [(w["x"], w["y"], w["z"]) for w in HOP]


def test_post_missions_takes_the_example_file(client: TestClient, keys: Keys) -> None:
    r = client.post(f"{API}/missions", json=json.loads(EXAMPLE.read_text()), headers=keys.owner)
    assert r.status_code == 201, r.text
    body = {**MINIMAL_SPEC, "mission": r.json()["name"]}
    assert client.post(f"{API}/studies", json=body, headers=keys.owner).status_code == 201


@pytest.mark.parametrize("gains", [NAMED, G], ids=["object", "list"])
def test_post_controllers_takes_both_gains_forms(client: TestClient, keys: Keys, gains: Any) -> None:
    r = client.post(f"{API}/controllers", json={"name": "both-forms", "gains": gains}, headers=keys.owner)
    assert r.status_code == 201, r.text
    assert client.get(f"{API}/controllers/{r.json()['id']}", headers=keys.owner).json()["gains"] == NAMED


@pytest.mark.parametrize(
    ("url", "patch", "field", "says"),
    [
        ("studies", {"warm_start": {"kp_pos": 1.0}}, "warm_start", "missing gain(s) ki_pos"),
        ("studies", {"warm_start": {**NAMED, "kd_att": -1.0}}, "warm_start", "kd_att"),
        ("studies", {"mission": {"wp": HOP}}, "mission", "unknown key 'wp'"),
        ("studies", {"mission": "x" * 101}, "mission", "at most 100"),
        ("studies", {"mission": {"waypoints": [{"x": 0, "y": 0, "z": -5}]}}, "mission.0", "z must be >= 0"),
        ("controllers", {"name": "c", "gains": [1.0] * 14}, "gains", "need 15 numbers"),
        ("controllers", {"name": "c", "gains": {"kp_pos": 1.0}}, "gains", "missing gain(s)"),
    ],
)
def test_bad_forms_are_422_naming_the_field(
    client: TestClient, keys: Keys, url: str, patch: dict[str, Any], field: str, says: str
) -> None:
    body = {**MINIMAL_SPEC, **patch} if url == "studies" else patch
    r = client.post(f"{API}/{url}", json=body, headers=keys.owner)
    assert r.status_code == 422, r.text
    fields = r.json()["error"]["fields"]
    assert fields[0]["field"] == field and says in fields[0]["reason"], fields


@pytest.mark.parametrize("mission", [HOP, {"waypoints": HOP}], ids=["list", "waypoints object"])
def test_post_evaluations_takes_both_mission_forms(
    client: TestClient, keys: Keys, store: Store, mission: Any
) -> None:
    from services.store.models import ControllerEvaluation

    r = client.post(f"{API}/controllers/1/evaluations", json={"mission": mission}, headers=keys.owner)
    assert r.status_code == 202, r.text
    with store.transaction() as s:
        row = s.get(ControllerEvaluation, r.json()["id"])
        assert row is not None
        wps = row.scenario["mission"]["waypoints"]
    assert [(w["x"], w["y"], w["z"]) for w in wps] == [(w["x"], w["y"], w["z"]) for w in HOP]
