"""Matrix products that give the same bits in every process.

OpenBLAS splits a product's sums by its thread count, so ``a @ b`` differs in the last bit between
a worker pinned to one thread and an API process with two. Products whose results are stored or
compared (the emission table, the noise map) run with BLAS held to one thread: the answer every
worker has always given.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager

from threadpoolctl import threadpool_limits


@contextmanager
def one_thread_blas() -> Iterator[None]:
    """Hold the BLAS thread pool to one thread inside the block (restored afterwards)."""
    with threadpool_limits(limits=1, user_api="blas"):
        yield
