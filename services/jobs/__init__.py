"""Jobs other than trials: controller evaluations, each seed a flight the scheduler dispatches.

- ``queries``: create an evaluation (the row and one queued flight per seed, together) and
  read evaluations back as plain values;
- ``dispatcher``: ``FlightDispatcher``, the scheduler's work source for flights (claim,
  submit as the executor's ``flight`` product, store the result, deadlines and retries);
- ``records``: the database steps of a flight's life (compare-and-set on every change);
- ``aggregate``: the mean over seeds an evaluation reports;
- ``payload``: a stored trace and noise map, decoded for readers (nothing is simulated).
"""

from __future__ import annotations

from services.jobs.dispatcher import FlightDispatcher

__all__ = ["FlightDispatcher"]
