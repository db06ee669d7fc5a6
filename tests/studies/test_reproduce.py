"""``hushtune reproduce``: a tiny campaign through the study service, its Tables 4-7, resume, bad input."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest
from sqlalchemy import func, select

from services.store import open_store
from services.store.models import Campaign, Study, Trial
from services.studies import paper_values
from services.studies.testing import REPO, evaluations_done, hushtune, python_env, wait_for


def _run(*args: str, timeout: float = 180) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "services.cli", "reproduce", *args],
        cwd=REPO,
        env=python_env(),
        capture_output=True,
        text=True,
        timeout=timeout,
    )


def test_paper_values_match_the_shipped_copy() -> None:
    shipped = json.loads((REPO / "sim" / "assets" / "gains_and_bounds.json").read_text())["paper_results"]
    assert {int(c): v for c, v in shipped["table4_best_cost"].items()} == paper_values.TABLE4_BEST_COST
    t5 = dict(shipped["table5_seconds_per_iteration"])
    assert t5.pop("single_simulation") == paper_values.TABLE5_SINGLE_SIMULATION_S
    assert t5 == paper_values.TABLE5_SECONDS_PER_ITERATION
    t6, t7 = shipped["table6_unseen_mission_cost_terms"], shipped["table7_unseen_mission_indicators"]
    assert (
        t6["baseline"] == paper_values.TABLE6_BASELINE
        and t6["gwo_turbulence"] == paper_values.TABLE6_OPTIMIZED
    )
    assert (
        t7["baseline"] == paper_values.TABLE7_BASELINE
        and t7["gwo_turbulence"] == paper_values.TABLE7_OPTIMIZED
    )


def test_tiny_reproduce_runs_a_campaign_and_prints_the_tables_beside_the_paper(tmp_path: Path) -> None:
    from sim.engine import evaluate
    from sim.gains import named_gains
    from sim.params import Scenario

    url = f"sqlite:///{tmp_path / 'r.db'}"
    args = ["--algorithms", "gwo", "--cases", "2", "--evals", "12", "--db", url, "--workers", "1"]
    out = _run(*args, "--json", "--out", str(tmp_path / "t.json"))
    assert out.returncode == 0, out.stderr[-3000:]
    data = json.loads(out.stdout)
    assert json.loads((tmp_path / "t.json").read_text()) == data
    tables = data["tables"]

    store = open_store(url)
    with store.transaction() as s:
        campaigns = list(s.scalars(select(Campaign)))
        assert len(campaigns) == 1 and campaigns[0].id == data["campaign_id"]
        assert campaigns[0].spec["paper_tables"] == data  # stored with the campaign
        study = s.scalar(select(Study))
        assert study is not None and study.campaign_id == data["campaign_id"]
        assert (study.algorithm, study.status, study.n_complete + study.n_failed) == ("gwo", "completed", 12)
        best_in_db = s.scalar(select(func.min(Trial.cost)).where(Trial.study_id == study.id))
    store.dispose()

    # Table 4: our best is the study's best trial; the paper's number for GWO case 2 sits beside it.
    (row,) = tables["table4"]["rows"]
    cell = row["cases"]["2"]
    assert row["algorithm"] == "gwo" and cell["ours"] == pytest.approx(best_in_db)
    assert cell["paper"] == 167.6 and cell["evaluations"] == 12
    manual_train = evaluate(
        named_gains("manual")[None, :], Scenario.default("training_composite", turbulence=False), [0]
    )[0].cost
    assert tables["table4"]["manual"]["2"]["ours"] == pytest.approx(manual_train)
    assert tables["table4"]["manual"]["2"]["paper"] == 218.2
    # Table 5: one row, our timing and the paper's 17.04 s per iteration.
    (t5,) = tables["table5"]["rows"]
    assert (t5["algorithm"], t5["case"], t5["evaluations"]) == ("gwo", 2, 12)
    assert t5["seconds_per_evaluation"] > 0 and t5["paper_seconds_per_iteration"] == 17.04
    # Tables 6-7: the best controller vs the manual gains on the unseen mission, the paper's beside.
    (t6,) = tables["table6"]["cases"]
    assert t6["best_algorithm"] == "gwo" and t6["condition"] == "calm"
    total = next(r for r in t6["rows"] if r["term"] == "total")
    assert (total["paper_baseline"], total["paper_optimized"]) == (289.59, 165.93)
    manual_unseen = evaluate(
        named_gains("manual")[None, :], Scenario.default("unseen_test", turbulence=False), [0]
    )[0].cost
    assert total["baseline"] == pytest.approx(manual_unseen)
    assert [r["term"] for r in t6["rows"]][:6] == list(paper_values.TABLE6_TERMS)
    (t7,) = tables["table7"]["cases"]
    assert [r["paper_baseline"] for r in t7["rows"]] == [46.11, 86.94, 426.57]
    assert all(r["baseline"] > 0 and r["optimized"] > 0 for r in t7["rows"])

    # The same command again: the same campaign, nothing re-run, the same tables as text.
    again = _run(*args)
    assert again.returncode == 0, again.stderr[-2000:]
    assert f"resuming campaign {data['campaign_id']}" in again.stderr
    assert "Table 4" in again.stdout and "Table 7" in again.stdout and "167.6" in again.stdout
    store = open_store(url)
    with store.transaction() as s:
        assert s.scalar(select(func.count()).select_from(Campaign)) == 1
        assert s.scalar(select(func.count()).select_from(Trial)) == 12
    store.dispose()


@pytest.mark.fault
def test_sigint_pauses_the_campaign_and_the_same_command_resumes_it(tmp_path: Path) -> None:
    url = f"sqlite:///{tmp_path / 'r.db'}"
    args = [
        "--algorithms",
        "pso",
        "--cases",
        "2,3",
        "--evals",
        "40",
        "--seed",
        "3",
        "--db",
        url,
        "--workers",
        "1",
        "--chunk-size",
        "2",
    ]
    proc = hushtune("reproduce", *args, "--no-progress", env=python_env(), log=tmp_path / "first.log")

    try:
        assert wait_for(lambda: evaluations_done(url) >= 6, timeout=90, step=0.05), (
            tmp_path / "first.log"
        ).read_text()
        proc.send_signal(signal.SIGINT)
        assert proc.wait(timeout=60) == 130, (tmp_path / "first.log").read_text()
    finally:
        if proc.poll() is None:
            proc.kill()
    store = open_store(url)
    with store.transaction() as s:
        before: list[Any] = list(
            s.execute(select(Study.id, Study.status, Study.campaign_id).order_by(Study.id))
        )
    assert len(before) == 2 and before[0].status == "paused" and before[1].status == "queued"

    out = _run(*args, "--json")
    assert out.returncode == 0, out.stderr[-3000:]
    data = json.loads(out.stdout)
    with store.transaction() as s:
        assert s.scalar(select(func.count()).select_from(Campaign)) == 1  # no second campaign
        after = list(s.execute(select(Study.id, Study.status, Study.campaign_id).order_by(Study.id)))
        numbers = list(
            s.scalars(select(Trial.number).where(Trial.study_id == before[0].id).order_by(Trial.number))
        )
    store.dispose()
    assert [r.id for r in after] == [r.id for r in before] and {r.campaign_id for r in after} == {
        data["campaign_id"]
    }
    assert {r.status for r in after} == {"completed"}
    assert numbers == list(range(40))
    assert [r["case"] for r in data["tables"]["table5"]["rows"]] == [2, 3]


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--algorithms", "gwo,nope"], "--algorithms: choose from"),
        (["--cases", "4"], "--cases: choose from"),
        (["--cases", "2,2"], "names an item twice"),
        (["--evals", "0"], "--evals"),
        (["--workers", "x"], "--workers"),
    ],
)
def test_bad_arguments_are_one_line_and_exit_2(tmp_path: Path, args: list[str], message: str) -> None:
    db = tmp_path / "never.db"
    out = _run(*args, "--db", f"sqlite:///{db}", timeout=60)
    assert out.returncode == 2
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and message in lines[0], out.stderr
    assert not db.exists()


@pytest.mark.slow
@pytest.mark.integration
def test_reproduce_on_celery_workers_gives_the_embedded_tables_bit_for_bit(
    tmp_path: Path, celery_fleet: str
) -> None:
    """``reproduce --executor celery`` with a real ``hushtune worker``: the same trials and Tables.

    The closest smaller version of ``reproduce --quick --executor celery`` (two algorithms, both
    calm and turbulent cases, 60 evaluations each): GWO on the paper's schedule collapses its
    last planned generation, so the evaluation cache is exercised on the distributed path too.
    """
    common = ["--algorithms", "gwo,pso", "--cases", "2,3", "--evals", "60", "--json"]
    local_url, celery_url = f"sqlite:///{tmp_path / 'local.db'}", f"sqlite:///{tmp_path / 'celery.db'}"
    local = _run(*common, "--db", local_url, "--workers", "1", timeout=600)
    assert local.returncode == 0, local.stderr[-3000:]
    remote = subprocess.run(
        [sys.executable, "-m", "services.cli", "reproduce", *common, "--db", celery_url,
         "--executor", "celery"],
        cwd=REPO, env=python_env(HUSHTUNE_BROKER_URL=celery_fleet), capture_output=True, text=True,
        timeout=600,
    )  # fmt: skip
    assert remote.returncode == 0, remote.stderr[-3000:]

    def trials(url: str) -> list[tuple[Any, ...]]:
        store = open_store(url)
        try:
            with store.transaction() as s:
                rows = s.execute(
                    select(Study.name, Trial.number, Trial.seed, Trial.gains, Trial.cost, Trial.cached_from)
                    .join(Study, Study.id == Trial.study_id)
                    .order_by(Study.id, Trial.number)
                ).all()
                return [(n.rsplit("-", 2)[-2:], k, seed, g, c, cf is None) for n, k, seed, g, c, cf in rows]
        finally:
            store.dispose()

    a, b = trials(local_url), trials(celery_url)
    assert len(a) == 4 * 60 and a == b
    assert sum(not simulated for *_, simulated in b) >= 2 * 29  # each GWO study's collapsed generation

    def table4(out: str) -> list[list[float]]:
        rows = json.loads(out)["tables"]["table4"]["rows"]
        return [[r["cases"][c]["ours"] for c in ("2", "3")] for r in rows]

    assert table4(local.stdout) == table4(remote.stdout)
