"""The physics preset over REST: `POST /studies` and controller evaluations (422 naming the part)."""

from __future__ import annotations

from fastapi.testclient import TestClient

from tests.api.conftest import MINIMAL_SPEC, Keys

API = "/api/v1"


def test_rest_study_with_realistic_physics_and_422(client: TestClient, keys: Keys) -> None:
    r = client.post(f"{API}/studies", json={**MINIMAL_SPEC, "physics": "realistic"}, headers=keys.owner)
    assert r.status_code == 201, r.text
    assert r.json()["spec"]["physics"]["preset"] == "realistic"
    bad = {**MINIMAL_SPEC, "physics": {"preset": "realistic", "settings": {"abort_penalty": -5}}}
    r = client.post(f"{API}/studies", json=bad, headers=keys.owner)
    assert r.status_code == 422, r.text
    assert r.json()["error"]["fields"][0]["field"] == "physics.settings.abort_penalty"


def test_rest_evaluation_takes_the_preset(client: TestClient, keys: Keys) -> None:
    ctrl = client.get(f"{API}/controllers?source=manual", headers=keys.reader).json()["data"][0]["id"]
    url = f"{API}/controllers/{ctrl}/evaluations"
    r = client.post(url, json={"physics": {"preset": "realistic", "settings": {"idle_rpm": -1}}},
                    headers=keys.owner)
    assert r.status_code == 422 and r.json()["error"]["fields"][0]["field"] == "physics.settings.idle_rpm"
    r = client.post(url, json={"physics": "realistic", "mission": "unseen_test"}, headers=keys.owner)
    assert r.status_code == 202, r.text
