"""Lookups "by id or name" stay unambiguous, and campaign cases keep their labels when a study goes.

- A mission or controller name made only of digits would read as an id on every lookup that takes
  either (``GET /missions/{id_or_name}``, ``controller:REF`` on the command line), so it is refused
  at creation with a 422 naming ``name``.
- A campaign summary labels each study by the case it was created for, stored with the campaign
  by study id, so deleting one study relabels none of the others.
"""

from __future__ import annotations

from fastapi.testclient import TestClient

from hushtune.names import GAIN_NAMES
from tests.api.conftest import Keys

API = "/api/v1"
HOP = [{"x": 0, "y": 0, "z": 5}, {"x": 5, "y": 0, "z": 5}]


def test_all_digit_names_are_refused_and_every_other_name_is_fetchable(
    client: TestClient, keys: Keys
) -> None:
    r = client.post(f"{API}/missions", json={"name": "12345", "waypoints": HOP}, headers=keys.owner)
    assert r.status_code == 422, r.text
    assert [f["field"] for f in r.json()["error"]["fields"]] == ["name"]
    gains = dict.fromkeys(GAIN_NAMES, 0.5)
    r = client.post(f"{API}/controllers", json={"name": "77", "gains": gains}, headers=keys.owner)
    assert r.status_code == 422 and [f["field"] for f in r.json()["error"]["fields"]] == ["name"]
    # Nothing was stored by the refused requests.
    names = [m["name"] for m in client.get(f"{API}/missions", headers=keys.reader).json()["data"]]
    assert "12345" not in names
    # A name with a digit and a letter is created and fetched by name and by id alike.
    r = client.post(f"{API}/missions", json={"name": "1e3", "waypoints": HOP}, headers=keys.owner)
    assert r.status_code == 201, r.text
    mid = r.json()["id"]
    assert client.get(f"{API}/missions/1e3", headers=keys.reader).json()["id"] == mid
    assert client.get(f"{API}/missions/{mid}", headers=keys.reader).json()["name"] == "1e3"
    # Ids past the column's range name no mission (404, not a database error).
    assert client.get(f"{API}/missions/99999999999", headers=keys.reader).status_code == 404


def test_campaign_labels_survive_deleting_a_study(client: TestClient, keys: Keys) -> None:
    body = {"name": "lab", "cases": [1, 2, 3], "algorithms": ["random"], "budget": {"max_evaluations": 4}}
    r = client.post(f"{API}/campaigns", json=body, headers=keys.owner)
    assert r.status_code == 201, r.text
    camp = r.json()
    first, second, third = camp["study_ids"]

    def labels() -> dict[int, str]:
        summ = client.get(f"{API}/campaigns/{camp['id']}/summary", headers=keys.reader).json()
        return {c["study_id"]: c["case"] for c in summ["best_cost"]}

    assert labels() == {first: "1", second: "2", third: "3"}
    assert client.delete(f"{API}/studies/{first}", headers=keys.owner).status_code == 204
    # Positions moved up; the labels did not.
    assert labels() == {second: "2", third: "3"}
    summ = client.get(f"{API}/campaigns/{camp['id']}/summary", headers=keys.reader).json()
    assert summ["cases"] == ["2", "3"]
