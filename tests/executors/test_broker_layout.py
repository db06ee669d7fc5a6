"""The Celery adoption code reads kombu's Redis key layout directly: pin it to the verified versions.

``CeleryExecutor.adopt`` finds an earlier scheduler's tasks in the queue's Redis lists, in
kombu's ``unacked`` hash and among the result backend's keys (see the note at the top of
``services/executors/celery_executor.py``). No public API promises that layout, so these
tests fail loudly when the installed versions leave the range it was verified on, or when a
real send no longer puts the keys where the code looks.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from services.executors.celery_executor import (
    LAYOUT_VERIFIED,
    PRIORITY_SEPARATOR,
    PRIORITY_STEPS,
    UNACKED_HASH,
    CeleryExecutor,
    unverified_layout_versions,
)
from services.studies.testing import celery_workers, wait_for

WHERE = "services/executors/celery_executor.py (CeleryExecutor._known_task_ids)"


def test_installed_versions_are_within_the_verified_range() -> None:
    problems = unverified_layout_versions()
    assert not problems, (
        f"Celery adoption relies on kombu's Redis key layout, verified for {LAYOUT_VERIFIED}; "
        f"{'; '.join(problems)}. Run tests/executors/test_broker_layout.py against the new "
        f"versions, fix {WHERE} if it fails, then widen LAYOUT_VERIFIED."
    )


def test_kombu_names_the_keys_as_the_code_expects() -> None:
    from kombu.transport import redis as transport

    assert transport.Channel.unacked_key == UNACKED_HASH, (
        f"kombu now keeps unacknowledged messages in {transport.Channel.unacked_key!r}, not "
        f"{UNACKED_HASH!r}: adoption of running tasks would silently find nothing; fix {WHERE}"
    )
    assert transport.Channel.sep == PRIORITY_SEPARATOR, f"kombu's priority separator changed; fix {WHERE}"
    steps = tuple(transport.PRIORITY_STEPS)
    assert steps == (0, *PRIORITY_STEPS), f"kombu's priority steps are now {steps}; fix {WHERE}"


def _message_ids(raw: list) -> set[str]:  # type: ignore[type-arg]
    ids = set()
    for m in raw:
        body = json.loads(m) if isinstance(m, (bytes, str)) else m
        ids.add(body["headers"]["id"])
    return ids


@pytest.mark.integration
def test_a_real_send_puts_the_keys_where_adoption_looks(redis_url: str, tmp_path: Path) -> None:
    import redis

    from sim.gains import named_gains
    from sim.params import Scenario

    client = redis.Redis.from_url(redis_url)
    ex = CeleryExecutor(redis_url, chunk_size=40, taper=False)
    g = [float(v) for v in named_gains("manual")]
    items = [(f"t:{i}", g, i) for i in range(40)]  # seconds of work: long enough to see it running
    assigned = ex.submit(Scenario.default().to_dict(), items)
    (task_id,) = set(assigned.values())
    # 1. Waiting: the message is in the queue's list (no worker runs yet).
    queued = [m for key in ex.queue_keys() for m in client.lrange(key, 0, -1)]
    assert task_id in _message_ids(queued), (
        f"a sent task is not in the Redis lists {ex.queue_keys()} (types: "
        f"{[client.type(k) for k in ex.queue_keys()]}); kombu's queue layout changed; fix {WHERE}"
    )
    assert CeleryExecutor(redis_url).adopt({task_id: list(assigned)}) == {task_id}
    with celery_workers(redis_url, 1, log_dir=tmp_path):
        # 2. Running: a worker holds it, unacknowledged (acks_late), in the unacked hash.
        backend = ex.app.backend
        assert wait_for(lambda: backend.get_task_meta(task_id).get("status") == "STARTED", 60, 0.01)
        assert client.type(UNACKED_HASH) == b"hash", f"kombu's {UNACKED_HASH!r} key is no hash; fix {WHERE}"
        held = [json.loads(v)[0] for v in client.hvals(UNACKED_HASH)]
        assert task_id in _message_ids(held), (
            f"a running task is not in the {UNACKED_HASH!r} hash as [message, exchange, routing_key]; "
            f"fix {WHERE}"
        )
        # 3. Finished: its state is under the backend's key for the task.
        assert wait_for(lambda: backend.get_task_meta(task_id).get("status") == "SUCCESS", 120, 0.05)
        key = backend.get_key_for_task(task_id)
        assert client.exists(key), f"no result key {key!r} after success; fix {WHERE}"
        assert CeleryExecutor(redis_url).adopt({task_id: list(assigned)}) == {task_id}
    ex.close()
