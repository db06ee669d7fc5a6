"""Executors: where simulation tasks run (``local`` process pool or ``celery`` fleet).

``make_executor(settings)`` picks one from the settings; both follow the
contract in ``services.executors.base`` and return identical results.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from services.executors.base import EVALUATION, FLIGHT, Executor, Item, Outcome
from services.executors.source import WorkSource

if TYPE_CHECKING:  # not imported at run time: every local pool process imports this package
    from services.settings import Settings


def make_executor(settings: Settings, *, workers: int | None = None) -> Executor:
    """The executor named by ``settings.executor`` (``local`` or ``celery``)."""
    if settings.executor == "local":
        from services.executors.local import LocalExecutor

        return LocalExecutor(
            workers=workers or settings.local_workers or None, chunk_size=settings.chunk_size
        )
    if settings.executor == "celery":
        from services.executors.celery_executor import CeleryExecutor

        return CeleryExecutor(
            settings.broker_url,
            settings.backend_url,
            chunk_size=settings.chunk_size,
            parallelism=settings.fleet_processes,
        )
    raise ValueError(f"executor: unknown executor {settings.executor!r}; use 'local' or 'celery'")


__all__ = ["EVALUATION", "FLIGHT", "Executor", "Item", "Outcome", "WorkSource", "make_executor"]
