"""Both executors run the real simulator and return identical results for identical input."""

from __future__ import annotations

import pytest

from services.executors.base import Outcome
from services.executors.local import LocalExecutor
from services.studies.testing import HOP, celery_workers, wait_for


def _scenario() -> dict:
    from sim.missions import Mission
    from sim.params import Scenario

    return Scenario.default(turbulence=True).replace(mission=Mission.from_waypoints(HOP)).to_dict()


def _items() -> list[tuple[str, list[float], int]]:
    from sim.gains import named_gains

    base = [float(g) for g in named_gains("manual")]
    damped = [float(g) for g in named_gains("manual-damped")]
    return [(f"k:{i}", base if i % 2 else damped, 100 + i) for i in range(5)]


def _collect(ex, n: int, timeout: float = 90) -> dict[str, Outcome]:  # type: ignore[no-untyped-def]
    got: dict[str, Outcome] = {}

    def more() -> bool:
        got.update({o.key: o for o in ex.poll(0.2)})
        return len(got) >= n

    assert wait_for(more, timeout, 0.0)
    return got


def _direct() -> list[dict]:
    from worker.evaluate import evaluate_payload

    items = _items()
    return evaluate_payload(_scenario(), [g for _, g, _ in items], [s for _, _, s in items])


def test_local_pool_matches_a_direct_call_bit_for_bit(local_pool: LocalExecutor) -> None:
    assigned = local_pool.submit(_scenario(), _items(), chunk_size=2)
    assert local_pool.parallelism == 2
    assert len(set(assigned.values())) == 3  # 5 candidates, 2 workers: chunks 2, 2, 1
    got = _collect(local_pool, 5)
    expected = _direct()
    for i in range(5):
        ev = dict(got[f"k:{i}"].result or {})
        ref = dict(expected[i])
        ev.pop("wall_time_s"), ref.pop("wall_time_s")
        assert ev == ref
        assert (got[f"k:{i}"].worker or "").startswith("local@")


def test_bad_input_becomes_an_error_outcome(local_pool: LocalExecutor) -> None:
    local_pool.submit({"mission": "nowhere"}, [("k:7", [1.0] * 15, 0)])
    out = _collect(local_pool, 1)["k:7"]
    assert out.result is None and "nowhere" in (out.error or "")


@pytest.mark.integration
def test_celery_matches_local_bit_for_bit(redis_url: str, tmp_path, local_pool: LocalExecutor) -> None:  # type: ignore[no-untyped-def]
    from services.executors.celery_executor import CeleryExecutor

    local_pool.submit(_scenario(), _items(), chunk_size=3)
    local = _collect(local_pool, 5)
    with celery_workers(redis_url, 1, log_dir=tmp_path):
        ex = CeleryExecutor(redis_url, chunk_size=3)
        ex.submit(_scenario(), _items())
        remote = _collect(ex, 5)
        ex.submit({"mission": "nowhere"}, [("k:9", [1.0] * 15, 0)])
        bad = _collect(ex, 1)["k:9"]
        ex.close()
    for k in local:
        a, b = dict(local[k].result or {}), dict(remote[k].result or {})
        a.pop("wall_time_s"), b.pop("wall_time_s")
        assert a == b
        assert (remote[k].worker or "").startswith("w0@")
    assert bad.result is None and "nowhere" in (bad.error or "")


def test_local_pool_recovers_from_a_killed_process() -> None:
    import os
    import signal

    with LocalExecutor(workers=1, chunk_size=5) as ex:
        ex.submit(_scenario(), _items())
        first = _collect(ex, 5)
        assert all(o.result is not None for o in first.values())
        pids = {int((o.worker or "").rsplit(":", 1)[1]) for o in first.values()}
        for pid in pids:
            os.kill(pid, signal.SIGKILL)
        # The dead process surfaces as error outcomes (or is replaced on submit); either way the
        # executor keeps working on a fresh pool.
        deadline_items = _items()
        ex.submit(_scenario(), deadline_items)
        out = _collect(ex, 5)
        if any(o.error for o in out.values()):
            ex.submit(_scenario(), deadline_items)
            out = _collect(ex, 5)
        assert all(o.result is not None for o in out.values())


@pytest.mark.integration
def test_celery_adopts_only_tasks_the_broker_still_knows(redis_url: str, tmp_path) -> None:  # type: ignore[no-untyped-def]
    from services.executors.celery_executor import CeleryExecutor

    # Sent while no worker runs: the message waits in the queue. A second executor (a
    # restarted scheduler) adopts it by id and receives its outcome once a worker starts;
    # an id that was never sent is not adopted.
    sender = CeleryExecutor(redis_url, chunk_size=5, taper=False)
    assigned = sender.submit(_scenario(), _items())
    task_id = assigned["k:0"]
    sender.close()
    heir = CeleryExecutor(redis_url)
    assert heir.adopt({"never-sent": ["k:99"], task_id: [f"k:{i}" for i in range(5)]}) == {task_id}
    assert heir.outstanding == 1
    with celery_workers(redis_url, 1, log_dir=tmp_path):
        got = _collect(heir, 5)
    assert sorted(got) == [f"k:{i}" for i in range(5)]
    assert all(o.result is not None and o.task_id == task_id for o in got.values())
    heir.close()


def test_flight_product_carries_the_exact_trace_and_noise_map(local_pool: LocalExecutor) -> None:
    import numpy as np

    from sim.acoustics.noise_map import ground_noise_map
    from sim.engine import simulate_trace
    from sim.params import Scenario
    from worker.codec import decode_array
    from worker.evaluate import NOISE_MAP_ARRAYS, TRACE_FIELDS

    key, gains, seed = _items()[1]
    assigned = local_pool.submit(_scenario(), _items()[:2], chunk_size=8, product="flight")
    assert len(set(assigned.values())) == 2  # flights go one per task
    got = _collect(local_pool, 2)[key].result
    assert got is not None
    scen = Scenario.from_dict(_scenario())
    trace = simulate_trace(np.asarray(gains), scen, seed)
    nmap = ground_noise_map(trace, scen.noise)
    for name in TRACE_FIELDS:
        np.testing.assert_array_equal(decode_array(got["trace"][name]), getattr(trace, name), strict=True)
    for name in NOISE_MAP_ARRAYS:
        np.testing.assert_array_equal(decode_array(got["noise_map"][name]), getattr(nmap, name), strict=True)
    assert got["noise_map"]["mean_swl_db"] == nmap.mean_swl_db
    ev, ref = dict(got["evaluation"]), _direct()[1]
    ev.pop("wall_time_s"), ref.pop("wall_time_s")
    assert ev == ref  # the flight's evaluation is the evaluation product's, bit for bit
