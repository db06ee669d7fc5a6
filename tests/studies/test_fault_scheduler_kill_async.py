"""Kill -9 the scheduler of asynchronous studies mid-run, start a new one: the run replays exactly.

For every algorithm in asynchronous mode (fleet-emulation objective, real ``hushtune
scheduler`` processes with their local pool): each scheduler is SIGKILLed while a study is in
the middle of its budget, until a last one finishes every study. Then:

- every trial recorded at the kill is unchanged afterwards (gains, seed order, and for the told
  ones their cost and position in the tell order): the resumed study continues from the record;
- the final run replays from its recorded order on a fresh optimizer, asking exactly the stored
  gains and ending in exactly the stored optimizer state (an uninterrupted run that saw the
  same arrival order), and every study ends with exactly its budget.
"""

from __future__ import annotations

import pytest

from hushtune.names import MULTI_OBJECTIVE_ALGORITHMS
from services.optimizers import ALGORITHMS as _ALL
from services.store.models import Study
from services.store.testing import migrated_store
from services.studies.service import create_study
from tests.studies.async_helpers import async_spec, check_replay, recorded
from tests.studies.helpers import kill_schedulers_until_done

# Asynchronous tells exist for the single-objective methods (the spec refuses the others).
ALGORITHMS = tuple(a for a in _ALL if a not in MULTI_OBJECTIVE_ALGORITHMS)

N = 24


@pytest.mark.fault
@pytest.mark.slow
def test_killed_scheduler_resumes_async_studies_from_the_recorded_order(tmp_path) -> None:  # type: ignore[no-untyped-def]
    url = f"sqlite:///{tmp_path / 'kill-async.db'}"
    store = migrated_store(url)
    with store.transaction(write=True) as s:
        victims = {
            alg: create_study(s, async_spec(f"victim-{alg}", alg, N, median_s=0.05)).id for alg in ALGORITHMS
        }
    at_kill: dict[str, list[tuple]] = {}
    open_ids = kill_schedulers_until_done(
        store, url, victims, chunk_size=1, log=tmp_path / "scheduler.log", deadline_s=300,
        kill_when=lambda st: st.status == "running" and 5 <= st.n_done <= N - 6,
        on_kill=lambda alg, st: at_kill.__setitem__(alg, recorded(store, victims[alg])),
    )  # fmt: skip
    assert not open_ids, (tmp_path / "scheduler.log").read_text()[-3000:]
    assert set(at_kill) == set(ALGORITHMS), sorted(at_kill)

    for alg, sid in victims.items():
        with store.transaction() as s:
            st = s.get(Study, sid)
            assert st is not None
            assert (st.status, st.n_done, st.next_number) == ("completed", N, N), alg
        final = {r[0]: r for r in recorded(store, sid)}
        for number, _status, gains, cost, asked_after, told_seq in at_kill[alg]:
            f = final[number]
            assert (f[2], f[4]) == (gains, asked_after), (alg, number)
            if told_seq is not None:
                assert (f[3], f[5]) == (cost, told_seq), (alg, number)
        check_replay(store, sid)
