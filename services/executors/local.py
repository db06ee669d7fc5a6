"""The local executor: a process pool on this machine (the embedded default).

Processes are spawned (not forked), so a worker never inherits the parent's
database connections or thread state, and each pins numba/BLAS to one thread
before importing the simulator: parallelism is one process per core.

Pool processes never outlive their parent: each one asks the kernel for SIGTERM when the
parent dies (``prctl(PR_SET_PDEATHSIG)`` on Linux, which also fires while the process is
inside a compiled kernel) and watches ``os.getppid()`` every half second everywhere, so a
SIGKILLed ``serve``, ``scheduler`` or ``tune`` leaves no orphan behind. ``close()`` does not
wait for running chunks: every caller has forgotten them by then (their trials are re-run
on resume), so it stops the processes at once.
"""

from __future__ import annotations

import contextlib
import ctypes
import multiprocessing
import os
import signal
import socket
import sys
import threading
import time
import uuid
from collections.abc import Iterable, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from typing import Any

from services.executors.base import EVALUATION, Executor, Item, Outcome

PARENT_WATCH_S = 0.5
"""How often a pool process checks that its parent still runs [s]."""
_PR_SET_PDEATHSIG = 1


def _watch_parent(parent_pid: int, deathsig: bool) -> None:
    """Exit this pool process as soon as ``parent_pid`` is no longer its parent (it died).

    Args:
        deathsig: also ask Linux for SIGTERM on the parent's death. The kernel sends it when
            the parent THREAD that spawned us ends, so only a pool spawned by the main thread
            (which lives as long as its process) sets it.
    """
    if deathsig and sys.platform.startswith("linux"):
        try:
            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(_PR_SET_PDEATHSIG, int(signal.SIGTERM), 0, 0, 0)
        except (OSError, AttributeError):
            pass  # the polling thread below still catches it

    def poll() -> None:
        while os.getppid() == parent_pid:
            time.sleep(PARENT_WATCH_S)
        os._exit(0)  # reparented: the parent is gone, and nobody will read our results

    threading.Thread(target=poll, name="hushtune-parent-watch", daemon=True).start()


def _init_worker(parent_pid: int | None = None, deathsig: bool = False) -> None:
    if parent_pid is not None:
        _watch_parent(parent_pid, deathsig)  # first: the parent may die while we import the simulator
    from worker.evaluate import pin_threads

    pin_threads(1)
    import sim.engine  # noqa: F401 - load (and JIT-cache) the simulator once per process


def _warm() -> None:
    """Fly one short hover so the rotor table and compiled kernels are loaded before real work."""
    from sim.compile import fly_hover

    fly_hover()


def _run_chunk(
    scenario: dict[str, Any], gains: list[list[float]], seeds: list[int], product: str
) -> tuple[str, list[dict]]:
    from worker.evaluate import run_payload

    return f"local@{socket.gethostname()}:{os.getpid()}", run_payload(scenario, gains, seeds, product)


class LocalExecutor(Executor):
    """Evaluate chunks in a pool of ``workers`` spawned processes (default: one per core).

    Args:
        workers: pool size; 0 or None means ``os.cpu_count()``.
        chunk_size: the largest number of candidates per task (chunks taper; ``taper_sizes``).
        taper: False for equal chunks (see ``Executor``).
        eager: start (and warm) the processes at once instead of on the first submit.
    """

    name = "local"

    def __init__(
        self, workers: int | None = None, chunk_size: int = 8, *, eager: bool = True, taper: bool = True
    ) -> None:
        self.workers = workers or os.cpu_count() or 1
        super().__init__(chunk_size, parallelism=self.workers, taper=taper)
        self._pool: ProcessPoolExecutor | None = None
        self._futures: dict[Future[Any], tuple[str, list[str]]] = {}
        self._warming: list[Future[Any]] = []
        if eager:
            # Start the processes now: they load the simulator while the caller is still
            # importing optimizers and opening the database.
            self._ensure_pool()

    def _ensure_pool(self) -> ProcessPoolExecutor:
        if self._pool is None:
            ctx = multiprocessing.get_context("spawn")
            # The warm-ups below spawn every process now, from this thread (one per submit
            # while none is idle), so the death signal is tied to this thread's life.
            deathsig = threading.current_thread() is threading.main_thread()
            self._pool = ProcessPoolExecutor(
                self.workers, mp_context=ctx, initializer=_init_worker, initargs=(os.getpid(), deathsig)
            )
            # Not tracked as tasks (their outcome is never reported); ``ready`` waits for them.
            self._warming = [self._pool.submit(_warm) for _ in range(self.workers)]
        return self._pool

    @property
    def ready(self) -> bool:
        """True once every warm-up hover has flown (or failed: the chunks then report why).

        Starts the pool if it has not started yet.
        """
        self._ensure_pool()
        return all(f.done() for f in self._warming)

    def submit(
        self,
        scenario: dict[str, Any],
        items: Sequence[Item],
        chunk_size: int | None = None,
        *,
        product: str = EVALUATION,
    ) -> dict[str, str]:
        chunks = self.chunks(items, chunk_size, product)
        pool = self._ensure_pool()
        assigned: dict[str, str] = {}
        for chunk in chunks:
            task_id = uuid.uuid4().hex
            keys = [key for key, _, _ in chunk]
            args = (scenario, [g for _, g, _ in chunk], [s for _, _, s in chunk], product)
            try:
                fut = pool.submit(_run_chunk, *args)
            except BrokenProcessPool:  # a pool process died since the last poll: start afresh
                self._discard_pool()
                pool = self._ensure_pool()
                fut = pool.submit(_run_chunk, *args)
            self._futures[fut] = (task_id, keys)
            assigned.update(dict.fromkeys(keys, task_id))
        return assigned

    def poll(self, timeout: float) -> list[Outcome]:
        if not self._futures:
            return []
        done, _ = wait(list(self._futures), timeout=timeout, return_when=FIRST_COMPLETED)
        out: list[Outcome] = []
        broken = False
        for fut in done:
            task_id, keys = self._futures.pop(fut)
            exc = fut.exception()
            if exc is None:
                worker, results = fut.result()
                out.extend(
                    Outcome(k, task_id, result=r, worker=worker) for k, r in zip(keys, results, strict=True)
                )
            else:
                broken = broken or isinstance(exc, BrokenProcessPool)
                msg = f"{type(exc).__name__}: {exc}"
                out.extend(Outcome(k, task_id, error=msg) for k in keys)
        if broken:
            # A pool process died (killed or crashed): every other future fails too; start afresh.
            self._discard_pool()
        return out

    def _discard_pool(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=False, cancel_futures=True)
            self._pool = None

    def forget(self, task_ids: Iterable[str]) -> None:
        drop = set(task_ids)
        for fut, (task_id, _) in list(self._futures.items()):
            if task_id in drop:
                fut.cancel()
                del self._futures[fut]

    @property
    def outstanding(self) -> int:
        return len(self._futures)

    def pids(self) -> list[int]:
        """The pool's process ids (empty before the pool starts)."""
        procs = getattr(self._pool, "_processes", None) or {}
        return sorted(int(pid) for pid in procs)

    def kill(self) -> None:
        """SIGKILL the pool processes now, without waiting (a forced exit of the parent)."""
        try:
            pids = self.pids()
        except RuntimeError:  # the pool's manager thread changed the dict meanwhile
            return
        for pid in pids:
            with contextlib.suppress(OSError):
                os.kill(pid, signal.SIGKILL)

    def close(self, timeout: float = 5.0) -> None:
        """Forget every task and stop the processes now (running chunks are not waited for).

        Processes that do not exit within ``timeout`` seconds of SIGTERM are killed.
        """
        self._futures.clear()
        pool, self._pool = self._pool, None
        if pool is None:
            return
        # NOTE: ProcessPoolExecutor has no public handle on its processes; `_processes`
        # (pid -> Process, cleared by shutdown) is stable across CPython 3.8-3.13.
        # Terminating them makes the shutdown immediate instead of waiting for the chunks
        # they are running.
        procs = list((getattr(pool, "_processes", None) or {}).values())
        # Cancel what waits and wake the pool's manager thread FIRST: it then drops the
        # cancelled futures before it notices the processes end (CPython 3.11 raises in its
        # manager thread if a cancelled future is still pending when the pool breaks).
        pool.shutdown(wait=False, cancel_futures=True)
        for proc in procs:
            if proc.is_alive():
                proc.terminate()
        end = time.monotonic() + timeout
        for proc in procs:
            proc.join(max(end - time.monotonic(), 0.0))
            if proc.is_alive():
                proc.kill()
                proc.join(1.0)
        pool.shutdown(wait=True, cancel_futures=True)
