"""What only the local pool does: survive a killed pool process (shared clauses: test_contract.py)."""

from __future__ import annotations

from services.executors.base import Outcome
from services.executors.local import LocalExecutor
from services.studies.testing import HOP, wait_for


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
