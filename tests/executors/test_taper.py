"""Tapered chunking: sizes cover the batch exactly and shrink so no worker waits long at its end."""

from __future__ import annotations

import heapq

import pytest
from hypothesis import given
from hypothesis import strategies as st

from services.executors.base import taper_sizes
from services.executors.local import LocalExecutor


@given(st.integers(0, 2000), st.integers(1, 64), st.integers(1, 32))
def test_sizes_cover_the_batch_and_shrink(n: int, chunk: int, workers: int) -> None:
    sizes = taper_sizes(n, chunk, workers)
    assert sum(sizes) == n
    assert all(1 <= s <= chunk for s in sizes)
    assert sizes == sorted(sizes, reverse=True)  # big first: workers take them in queue order
    left = n
    for size in sizes:  # no chunk is more than its share of the work still queued
        assert size <= -(-left // workers)
        left -= size
    if workers >= 2 and n >= 2:
        assert sizes[-1] == 1  # the generation ends on a single mission


def test_known_sequence() -> None:
    # 64 candidates, chunks of 8, two workers: remaining / 2, capped at 8.
    assert taper_sizes(64, 8, 2) == [8, 8, 8, 8, 8, 8, 8, 4, 2, 1, 1]
    assert taper_sizes(64, 8, 1) == [8] * 8  # one worker: nothing to balance
    assert taper_sizes(5, 2, 2) == [2, 2, 1]


def _makespan(sizes: list[int], workers: int, durations: list[float]) -> float:
    """Greedy list scheduling in queue order: the next chunk goes to the first free worker."""
    free = [0.0] * workers
    start = 0
    for s in sizes:
        t = heapq.heappop(free)
        heapq.heappush(free, t + sum(durations[start : start + s]))
        start += s
    return max(free)


def test_taper_shortens_the_generation_against_equal_chunks() -> None:
    # Missions of uneven length (as aborted and completed flights are): the tapered plan
    # ends within one mission of the ideal (total / workers); equal chunks of 8 do not.
    durations = [0.02 + 0.05 * ((7 * i) % 11) / 10 for i in range(64)]
    ideal = sum(durations) / 2
    equal = _makespan([8] * 8, 2, durations)
    tapered = _makespan(taper_sizes(64, 8, 2), 2, durations)
    assert tapered <= ideal + 2 * max(durations)
    assert tapered < equal


def test_bad_arguments() -> None:
    with pytest.raises(ValueError, match="parallelism"):
        taper_sizes(4, 2, 0)
    from services.executors.celery_executor import CeleryExecutor

    with pytest.raises(ValueError, match="parallelism"):
        CeleryExecutor("redis://127.0.0.1:6379/15", parallelism=0)  # built, never connected


def test_untapered_executor_keeps_equal_chunks() -> None:
    ex = LocalExecutor(workers=2, chunk_size=3, eager=False, taper=False)
    items = [(i, [0.0] * 15, i) for i in range(7)]
    assert [len(c) for c in ex.chunks(items, None)] == [3, 3, 1]
    tapered = LocalExecutor(workers=2, chunk_size=3, eager=False)
    assert [len(c) for c in tapered.chunks(items, None)] == taper_sizes(7, 3, 2)
