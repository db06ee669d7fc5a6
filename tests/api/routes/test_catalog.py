"""Missions and controllers: preloaded rows, create (422/409), read (404), delete (403/409)."""

from __future__ import annotations

import pytest
from fastapi.testclient import TestClient

from hushtune.names import GAIN_NAMES
from tests.api.conftest import Keys

API = "/api/v1"
GAINS = dict.fromkeys(GAIN_NAMES, 0.5)


def test_paper_missions_preloaded_and_readable_by_name(client: TestClient, keys: Keys) -> None:
    page = client.get(f"{API}/missions", headers=keys.reader).json()
    names = [m["name"] for m in page["data"]]
    assert names[:2] == ["training_composite", "unseen_test"]
    m = client.get(f"{API}/missions/unseen_test", headers=keys.reader).json()
    assert (
        m["builtin"]
        and len(m["waypoints"]) == 8
        and m["waypoints"][-1]
        == {
            "x": 0,
            "y": 0,
            "z": 2,
            "cruise_speed_m_s": None,
        }
    )
    assert client.get(f"{API}/missions/{m['id']}", headers=keys.reader).json()["name"] == "unseen_test"
    assert client.get(f"{API}/missions/nope", headers=keys.reader).status_code == 404


def test_create_mission_validated(client: TestClient, keys: Keys) -> None:
    body = {
        "name": "hop",
        "waypoints": [{"x": 0, "y": 0, "z": 5}, {"x": 10, "y": 0, "z": 5, "cruise_speed_m_s": 3}],
    }
    r = client.post(f"{API}/missions", json=body, headers=keys.owner)
    assert r.status_code == 201 and r.json()["owner_key_id"] == keys.ids["owner"]
    assert client.post(f"{API}/missions", json=body, headers=keys.owner).status_code == 409
    assert client.post(f"{API}/missions", json=body, headers=keys.reader).status_code == 403
    for wp, field in (
        ({"x": 0, "y": 0, "z": -1}, "waypoints.0.z"),
        ({"x": 0, "y": 0, "z": 1e6}, "waypoints.0.z"),
        ({"x": 0, "y": 0, "z": 5, "cruise_speed_m_s": 0}, "waypoints.0.cruise_speed_m_s"),
        ({"x": "far", "y": 0, "z": 5}, "waypoints.0.x"),
        ({"x": 0, "y": 0}, "waypoints.0.z"),
    ):
        r = client.post(f"{API}/missions", json={"name": "bad", "waypoints": [wp]}, headers=keys.owner)
        assert r.status_code == 422, wp
        assert r.json()["error"]["fields"][0]["field"] == field
    r = client.post(f"{API}/missions", json={"name": "empty", "waypoints": []}, headers=keys.owner)
    assert r.status_code == 422 and r.json()["error"]["fields"][0]["field"] == "waypoints"
    # The new mission can be flown by a study.
    spec = {"name": "s", "algorithm": "random", "mission": "hop", "budget": {"max_evaluations": 2}}
    assert client.post(f"{API}/studies", json=spec, headers=keys.owner).status_code == 201


def test_manual_controller_preloaded(client: TestClient, keys: Keys) -> None:
    page = client.get(f"{API}/controllers", headers=keys.reader).json()
    manual = [c for c in page["data"] if c["name"] == "manual-ziegler-nichols"]
    assert len(manual) == 1 and manual[0]["source"] == "manual"
    assert manual[0]["gains"]["kp_att"] == 20.0 and manual[0]["gains"]["kp_vsp"] == 150.0
    assert client.get(f"{API}/controllers?source=manual", headers=keys.reader).json()["count"] == 1
    assert client.get(f"{API}/controllers/{manual[0]['id']}", headers=keys.reader).status_code == 200
    assert client.get(f"{API}/controllers/9999", headers=keys.reader).status_code == 404
    # Nobody owns the preloaded baseline: only an admin may delete it.
    assert client.delete(f"{API}/controllers/{manual[0]['id']}", headers=keys.owner).status_code == 403


def test_create_and_delete_controller(client: TestClient, keys: Keys) -> None:
    r = client.post(f"{API}/controllers", json={"name": "mine", "gains": GAINS}, headers=keys.owner)
    assert r.status_code == 201
    cid = r.json()["id"]
    assert (
        client.post(
            f"{API}/controllers", json={"name": "mine", "gains": GAINS}, headers=keys.other
        ).status_code
        == 409
    )
    assert client.delete(f"{API}/controllers/{cid}", headers=keys.other).status_code == 403
    assert client.delete(f"{API}/controllers/{cid}", headers=keys.owner).status_code == 204
    assert client.get(f"{API}/controllers/{cid}", headers=keys.reader).status_code == 404
    assert client.delete(f"{API}/controllers/{cid}", headers=keys.owner).status_code == 404


@pytest.mark.parametrize(
    "gains",
    [{**GAINS, "kp_pos": -1.0}, {k: v for k, v in GAINS.items() if k != "kd_vsp"}, {**GAINS, "kp_yaw": 1.0}],
)
def test_bad_gains_are_422(client: TestClient, keys: Keys, gains: dict) -> None:
    r = client.post(f"{API}/controllers", json={"name": "bad", "gains": gains}, headers=keys.owner)
    field = r.json()["error"]["fields"][0]["field"]
    # A bad value is named by its own gain (`gains.kp_pos`); a missing or unknown one by `gains`.
    assert r.status_code == 422 and field == ("gains.kp_pos" if gains.get("kp_pos") == -1.0 else "gains")


def test_evaluation_requests_validated(client: TestClient, keys: Keys) -> None:
    cid = client.get(f"{API}/controllers", headers=keys.reader).json()["data"][0]["id"]
    url = f"{API}/controllers/{cid}/evaluations"
    for body, field in (
        ({"mission": "nowhere"}, "mission"),
        ({"seeds": []}, "seeds"),
        ({"seeds": [1, 1]}, "seeds"),
        ({"seeds": [-1]}, "seeds"),
        ({"mission": [{"x": 0, "y": 0, "z": -3}]}, "mission.0"),
        ({"turbulence": {"enabled": "sometimes"}}, "turbulence.enabled"),
    ):
        r = client.post(url, json=body, headers=keys.owner)
        assert r.status_code == 422, body
        assert r.json()["error"]["fields"][0]["field"].startswith(field), r.json()
    assert client.post(f"{API}/controllers/9999/evaluations", json={}, headers=keys.owner).status_code == 404
    assert client.post(url, json={}, headers=keys.reader).status_code == 403
    r = client.post(url, json={"mission": "unseen_test", "seeds": [0, 1]}, headers=keys.owner)
    assert r.status_code == 202
    ev = r.json()
    assert ev["status"] == "queued" and ev["seeds"] == [0, 1] and ev["mission"] == "unseen_test"
    assert client.get(f"{API}/evaluations/{ev['id']}", headers=keys.reader).json()["id"] == ev["id"]
    assert client.get(f"{API}/evaluations/{ev['id']}/trace", headers=keys.reader).status_code == 409
    assert client.get(f"{API}/evaluations/9999", headers=keys.reader).status_code == 404
    assert client.get(f"{API}/controllers/{cid}/evaluations", headers=keys.reader).json()["count"] == 1
