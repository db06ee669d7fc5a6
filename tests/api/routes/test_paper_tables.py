"""`GET /campaigns/{id}/paper-tables` and `GET /algorithms`.

The tables endpoint serves what `hushtune reproduce` stored and printed: a real (tiny) reproduce run
through the study service fills the campaign, and the endpoint's text is the command's own output,
its paper column the paper's printed numbers (``/work/shared/reference/paper.txt``, Tables 4-7,
copied here by hand), its "ours" the studies' best costs as the API reports them.
"""

from __future__ import annotations

import pytest
from fastapi.testclient import TestClient

from hushtune.names import ALGORITHMS
from tests.api.conftest import Keys

API = "/api/v1"


def run_reproduce(db_url: str, capsys: pytest.CaptureFixture[str]) -> tuple[int, str]:
    """`hushtune reproduce` on two algorithms, case 2, 4 evaluations each; its campaign id and stdout."""
    from services.cli import main

    args = ["reproduce", "--algorithms", "random,gwo", "--cases", "2", "--evals", "4", "--workers", "1"]
    assert main([*args, "--db", db_url, "--no-progress"]) == 0
    out = capsys.readouterr()
    campaign = int(out.out.rsplit("campaign ", 1)[1].split(":")[0])
    return campaign, out.out


@pytest.mark.slow
def test_paper_tables_are_what_reproduce_printed(
    client: TestClient, keys: Keys, db_url: str, capsys: pytest.CaptureFixture[str]
) -> None:
    campaign, printed = run_reproduce(db_url, capsys)
    r = client.get(f"{API}/campaigns/{campaign}/paper-tables", headers=keys.reader)
    assert r.status_code == 200, r.text
    body = r.json()
    assert body["campaign_id"] == campaign and body["name"].startswith("reproduce-")
    assert body["config"]["algorithms"] == ["random", "gwo"] and body["config"]["cases"] == [2]
    # One source of truth: the text is the command's output, table for table.
    assert printed.startswith(body["text"] + "\n"), (printed, body["text"])
    t = body["tables"]
    # The paper's numbers (Table 4: manual 218.2, GWO case 2 167.6; Table 6 totals; Table 7 means).
    assert t["table4"]["manual"]["2"]["paper"] == 218.2
    by_algo = {row["algorithm"]: row["cases"]["2"] for row in t["table4"]["rows"]}
    assert by_algo["gwo"]["paper"] == 167.6 and by_algo["random"]["paper"] is None
    rows6 = {row["term"]: row for row in t["table6"]["cases"][0]["rows"]}
    assert (rows6["total"]["paper_baseline"], rows6["total"]["paper_optimized"]) == (289.59, 165.93)
    rows7 = {row["key"]: row for row in t["table7"]["cases"][0]["rows"]}
    assert (rows7["mean_spl_db"]["paper_baseline"], rows7["mean_spl_db"]["paper_optimized"]) == (46.11, 41.95)
    assert rows7["mean_power_w"]["unit"] == "%" and rows7["mean_swl_db"]["unit"] == "dB"
    # Ours: each study's best cost and evaluations as the API reports them.
    studies = client.get(f"{API}/studies?campaign_id={campaign}", headers=keys.reader).json()["data"]
    assert len(studies) == 2
    for s in studies:
        assert by_algo[s["algorithm"]]["ours"] == s["progress"]["best_cost"]
        assert by_algo[s["algorithm"]]["evaluations"] == s["progress"]["evaluations_done"] == 4
    # Table 6's change is (optimized - baseline) / baseline, in percent.
    total = rows6["total"]
    assert total["change_pct"] == pytest.approx(
        100 * (total["optimized"] - total["baseline"]) / total["baseline"]
    )


def test_paper_tables_404_401_422(client: TestClient, keys: Keys) -> None:
    body = {"name": "mine", "cases": [2], "algorithms": ["gwo"], "budget": {"max_evaluations": 4}}
    made = client.post(f"{API}/campaigns", json=body, headers=keys.owner).json()["id"]
    r = client.get(f"{API}/campaigns/{made}/paper-tables", headers=keys.reader)
    assert (
        r.status_code == 404 and "only campaigns made by hushtune reproduce" in r.json()["error"]["message"]
    )
    assert client.get(f"{API}/campaigns/99999/paper-tables", headers=keys.reader).status_code == 404
    assert client.get(f"{API}/campaigns/{made}/paper-tables").status_code == 401
    r = client.get(f"{API}/campaigns/0/paper-tables", headers=keys.reader)
    assert r.status_code == 422 and r.json()["error"]["fields"][0]["field"] == "campaign_id"


def test_algorithms_list_the_registry_with_their_defaults(client: TestClient, keys: Keys) -> None:
    from services.studies.spec import POPULATION_ALGORITHMS

    r = client.get(f"{API}/algorithms", headers=keys.reader)
    assert r.status_code == 200, r.text
    data = r.json()["data"]
    assert [a["name"] for a in data] == list(ALGORITHMS)
    assert {a["name"] for a in data if a["population"]} == set(POPULATION_ALGORITHMS)
    pops = {a["name"]: a["settings"].get("population") for a in data if a["population"]}
    # the paper's population of 30; the multi-objective methods keep pymoo's 100
    assert pops == {"ga": 30, "pso": 30, "gwo": 30, "cmaes": 30, "nsga2": 100, "smsemoa": 100}
    assert all(a["summary"] for a in data) and "Eq. 23-26" in data[ALGORITHMS.index("gwo")]["summary"]
    assert client.get(f"{API}/algorithms").status_code == 401
    # Every listed default is accepted back as a study's settings.
    gwo = data[ALGORITHMS.index("gwo")]
    spec = {
        "name": "defaults",
        "algorithm": "gwo",
        "settings": gwo["settings"],
        "budget": {"max_evaluations": 30},
    }
    assert client.post(f"{API}/studies", json=spec, headers=keys.owner).status_code == 201
