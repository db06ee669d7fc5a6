"""Helpers of the asynchronous-study tests: an emulated spec and the replay check."""

from __future__ import annotations

import json
from typing import Any

import numpy as np
from sqlalchemy import select

from services.optimizers import make_optimizer
from services.store.db import Store
from services.store.models import Study, Trial
from services.studies.asynchronous import replay
from services.studies.spec import parse_spec
from services.studies.testing import short_spec


def async_spec(name: str, algorithm: str, n: int, median_s: float = 0.02, **extra: Any) -> dict[str, Any]:
    """A short asynchronous study whose evaluations sleep ~``median_s`` (fleet emulation)."""
    return short_spec(
        name,
        algorithm,
        n=n,
        mode="asynchronous",
        benchmark=True,
        emulation={"median_s": median_s, "sigma": 0.5, "function": "rastrigin"},
        **extra,
    )


def _comparable(state: dict[str, Any]) -> dict[str, Any]:
    """A state without ``cmaes``' never-written scratch buffer (``np.empty``: uninitialized bytes)."""
    out = json.loads(json.dumps(state))
    cma = out.get("algo", {}).get("cma")
    if isinstance(cma, dict):
        cma.pop("_funhist_values", None)
    return out


def recorded(store: Store, study_id: int) -> list[tuple]:
    """(number, status, gains, cost, asked_after, told_seq) of every trial, in number order."""
    with store.transaction() as s:
        rows = s.scalars(select(Trial).where(Trial.study_id == study_id).order_by(Trial.number))
        return [(t.number, t.status, t.gains, t.cost, t.asked_after, t.told_seq) for t in rows]


def check_replay(store: Store, study_id: int) -> None:
    """The recorded order, replayed on a fresh optimizer, asks the stored gains and ends in the stored state.

    Also: the tell order is a permutation 1..N and every trial was asked before it was told.
    """
    with store.transaction() as s:
        study = s.get(Study, study_id)
        assert study is not None
        spec = parse_spec(study.spec)
        seed, warm, state = int(study.seed), study.warm_start_gains, study.optimizer_state
    rows = recorded(store, study_id)
    assert sorted(r[5] for r in rows) == list(range(1, len(rows) + 1))
    assert all(r[4] is not None and r[4] < r[5] for r in rows)
    opt = make_optimizer(spec.optimizer_spec(), 15, spec.bounds(), seed, warm_start=warm)
    asked = replay(opt, [(r[0], r[2], r[3], r[4], r[5]) for r in rows])
    assert [np.asarray(r[2], dtype=np.float64).tobytes() for r in rows] == [x.tobytes() for x in asked]
    assert _comparable(opt.state()) == _comparable(state)
