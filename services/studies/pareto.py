"""A multi-objective study's Pareto front: kept up to date at each tell, read as a result.

The front lives in ``studies.pareto`` (JSON), updated in the transaction that tells a
generation (`update_front`), so reading it never scans the trials table:

- ``front``: trial numbers of the non-dominated feasible trials so far (ties: all kept),
  ``F``: their objective vectors in minimized form (maximized objectives negated);
- ``ref``: the hypervolume reference point, fixed at the first generation with a feasible
  trial: per objective its worst value there plus 10 % of its range (or of its magnitude),
  so the hypervolume of later fronts is comparable over the study's life;
- ``history``: ``[evaluations told, hypervolume]`` after every told generation.

`study_front` is the one read of it (``GET /studies/{id}/pareto``, ``hushtune studies pareto``):
the front's trials with their gains, objectives (natural signs) and Eq. 17 decomposition, sorted
by the first objective, the knee point (``services.optimizers._pareto.knee_point``) and the
hypervolume history.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from sqlalchemy import select
from sqlalchemy.orm import Session

from hushtune.errors import ConflictError
from hushtune.names import METRIC_NAMES, TERM_NAMES
from services.optimizers._pareto import hypervolume, knee_point, nondominated_mask
from services.store.models import Trial
from services.studies import objectives as objs_mod
from services.studies.service import get_study

REF_MARGIN = 0.1


class NotMultiObjective(ConflictError):
    """The study has no objectives, so no front (HTTP 409)."""


def _reference(F: np.ndarray) -> list[float]:
    hi, lo = F.max(axis=0), F.min(axis=0)
    span = np.where(hi > lo, hi - lo, np.maximum(np.abs(hi), 1.0))
    return [float(v) for v in hi + REF_MARGIN * span]


def update_front(pareto: dict[str, Any] | None, numbers: list[int], F: np.ndarray,
                 n_told: int) -> dict[str, Any]:
    """The study's new ``pareto`` after telling trials ``numbers`` with minimized vectors ``F``.

    Args:
        pareto: the stored value (None before the first generation).
        numbers: trial numbers of the told rows; F: float[m, k], +inf rows for infeasible trials.
        n_told: evaluations told so far, this generation included (the history's x).

    Returns:
        A new dict (the JSON column is replaced, never mutated in place).
    """
    old = pareto or {"front": [], "F": [], "ref": None, "history": []}
    ok = np.isfinite(F).all(axis=1)
    nums = list(old["front"]) + [int(n) for n, good in zip(numbers, ok, strict=True) if good]
    k = F.shape[1]
    P = np.concatenate([np.asarray(old["F"], dtype=np.float64).reshape(-1, k), F[ok]])
    keep = nondominated_mask(P) if P.shape[0] else np.zeros(0, dtype=bool)
    nums = [n for n, m in zip(nums, keep, strict=True) if m]
    P = P[keep]
    ref = old["ref"]
    if ref is None and P.shape[0]:
        ref = _reference(F[ok])
    hv = hypervolume(P, np.asarray(ref)) if ref is not None and P.shape[0] else 0.0
    history = [*old["history"], [int(n_told), float(hv)]]
    return {"front": nums, "F": P.tolist(), "ref": ref, "history": history}


@dataclass(frozen=True)
class FrontPoint:
    """One trial of the front: its objectives (natural signs) and decomposition."""

    number: int
    trial_id: int
    gains: list[float]
    objectives: dict[str, float]
    cost: float | None
    terms: dict[str, float | None]
    metrics: dict[str, Any]
    knee: bool


@dataclass(frozen=True)
class Front:
    """A study's front as a result (see the module docstring); ``points`` may be one page of it."""

    study_id: int
    objectives: list[dict[str, Any]]
    count: int
    offset: int
    points: list[FrontPoint]
    knee: FrontPoint | None
    hypervolume: float | None
    reference_point: list[float] | None
    history: list[list[float]]
    evaluations_told: int

    @property
    def knee_number(self) -> int | None:
        return None if self.knee is None else self.knee.number


def _point(t: Trial, objs: list[dict[str, Any]], knee: int | None) -> FrontPoint:
    vec = t.objectives or []
    return FrontPoint(
        number=t.number, trial_id=t.id, gains=list(t.gains),
        objectives={o["name"]: float(v) for o, v in zip(objs, vec, strict=True)},
        cost=t.cost, terms={n: getattr(t, n) for n in TERM_NAMES},
        metrics={n: getattr(t, n) for n in METRIC_NAMES}, knee=t.number == knee,
    )


def study_front(session: Session, study_id: int, *, limit: int | None = None, offset: int = 0) -> Front:
    """The stored front of a study with its trials' gains and decomposition, one page of it.

    Args:
        limit: most points returned (None: all), sorted by the first objective (minimized
            form), then trial number; offset: points skipped. The knee comes with every page.

    Raises:
        StudyNotFound: no such study. NotMultiObjective: the study has no objectives.
    """
    study = get_study(session, study_id)
    objs = objs_mod.of_spec(study.spec)
    if objs is None:
        raise NotMultiObjective(f"study {study_id} has no objectives (a single-objective study has no front)")
    p = study.pareto or {"front": [], "F": [], "ref": None, "history": []}
    numbers = np.asarray([int(n) for n in p["front"]], dtype=np.int64)
    F = np.asarray(p["F"], dtype=np.float64).reshape(len(numbers), len(objs))
    knee = int(numbers[knee_point(F)]) if len(numbers) else None
    order = np.lexsort((numbers, F[:, 0])) if len(numbers) else np.zeros(0, dtype=np.int64)
    page = [int(numbers[i]) for i in order[offset: None if limit is None else offset + limit]]
    wanted = set(page) | ({knee} if knee is not None else set())
    rows: dict[int, Trial] = {}
    if wanted:
        stmt = select(Trial).where(Trial.study_id == study_id, Trial.number.in_(sorted(wanted)))
        rows = {t.number: t for t in session.scalars(stmt)}
    hist = [list(h) for h in p["history"]]
    return Front(study_id=study_id, objectives=objs, count=len(numbers), offset=offset,
                 points=[_point(rows[n], objs, knee) for n in page],
                 knee=None if knee is None else _point(rows[knee], objs, knee),
                 hypervolume=hist[-1][1] if hist else None, reference_point=p["ref"], history=hist,
                 evaluations_told=int(hist[-1][0]) if hist else 0)
