"""The catalog of named things studies refer to: missions and controllers.

Writes only (reads are in ``services.store.queries``): the preloaded rows (the two paper
missions, the manual gains), users' missions and gain sets, and the automated Ziegler-Nichols
controller. The best controller of a study is not written here but by the scheduler, when the
study ends (``services.studies.records.store_best_controller``).

Functions taking a ``session`` run inside the caller's unit of work; those taking the ``Store``
open their own (``seed`` and ``ensure_ziegler_nichols`` must not hold a write transaction while
they work: several API processes may start at once, and the Ziegler-Nichols procedure flies
hundreds of simulations).
"""

from __future__ import annotations

import logging
import threading
from collections.abc import Callable, Sequence
from typing import Any

from sqlalchemy.orm import Session

from hushtune.errors import ConflictError, FieldError, NotFoundError
from hushtune.names import N_GAINS, EvaluationStatus
from services.store import queries
from services.store.db import Store, StoreError
from services.store.models import Controller, ControllerEvaluation, Mission
from services.store.queries import ZIEGLER_NICHOLS_CONTROLLER

log = logging.getLogger("hushtune.catalog")

MANUAL_CONTROLLER = "manual-ziegler-nichols"
"""The preloaded controller holding the paper's manual gains."""

MISSION_DESCRIPTIONS = {
    "training_composite": "Training mission of the paper (Figure 8): transits, climb, descents, hops.",
    "unseen_test": "Unseen test mission of the paper (Figure 8, Tables 6-7).",
}

_ZN_LOCK = threading.Lock()


class NameTaken(ConflictError):
    """A mission or controller with that name exists (names are unique)."""

    field = "name"


def seed(store: Store) -> None:
    """Insert the packaged missions and the manual controller where they are missing.

    Idempotent and safe when several processes start at once: a row already present (or
    inserted by a concurrent process, seen as a store error on the unique name) is left as it is.
    """
    from sim.gains import named_gains
    from sim.missions import MISSION_NAMES, load_mission

    def packaged(name: str) -> Callable[[], Mission]:
        def make() -> Mission:
            m = load_mission(name)
            waypoints = m.to_dict()["waypoints"]
            return Mission(
                name=m.name,
                description=MISSION_DESCRIPTIONS.get(m.name, ""),
                waypoints=waypoints,
                builtin=True,
            )

        return make

    for name in MISSION_NAMES:
        _insert_if_missing(store, name, queries.mission_named, packaged(name))
    _insert_if_missing(
        store,
        MANUAL_CONTROLLER,
        queries.controller_named,
        lambda: Controller(
            name=MANUAL_CONTROLLER,
            description="The paper's manual Ziegler-Nichols gains (the baseline of Tables 4-7).",
            source="manual",
            gains=[float(v) for v in named_gains("manual")],
        ),
    )


def _insert_if_missing(
    store: Store, name: str, find: Callable[[Session, str], Any], make: Callable[[], Any]
) -> None:
    try:
        with store.transaction(write=True) as session:
            if find(session, name) is None:
                session.add(make())
    except StoreError as exc:  # a concurrent starter won the race on the unique name
        log.info("seeding %r skipped: %s", name, exc)


def check_name(name: str) -> None:
    """Refuse an all-digit name: missions and controllers are looked up "by id or name", digits first.

    ``GET /missions/{id_or_name}``, ``warm_start: {"controller": ...}`` given on the command line
    as ``controller:REF`` and ``evaluate --gains controller:REF`` read digits as an id, so a
    mission or controller named ``"42"`` could be created but never fetched by its name.

    Raises:
        FieldError: naming ``name``.
    """
    if name.isdigit():
        raise FieldError("name", "must not be all digits (it would read as an id); add a letter")


def create_mission(
    session: Session,
    *,
    name: str,
    description: str,
    waypoints: list[dict[str, Any]],
    owner_key_id: int | None,
) -> Mission:
    """Store a mission the simulator accepts (names are unique and cannot shadow the packaged ones).

    Raises:
        FieldError: naming ``name`` when it is all digits (it would read as an id), or
            ``waypoints`` when the simulator refuses them.
        NameTaken: the name is taken.
    """
    from services.studies.resolve import sim_mission

    check_name(name)
    sim_mission(waypoints, name=name, field="waypoints")
    if queries.mission_named(session, name) is not None:
        raise NameTaken(f"a mission named {name!r} exists")
    row = Mission(
        name=name, description=description, waypoints=waypoints, builtin=False, owner_key_id=owner_key_id
    )
    session.add(row)
    session.flush()
    return row


def create_controller(
    session: Session, *, name: str, description: str, gains: Sequence[float], owner_key_id: int | None
) -> Controller:
    """Store a user's gain set (15 gains in ``GAIN_NAMES`` order).

    Raises:
        FieldError: naming ``name`` when it is all digits, or ``gains`` when there are not 15.
        NameTaken: the name is taken.
    """
    check_name(name)
    if len(gains) != N_GAINS:
        raise FieldError("gains", f"expected {N_GAINS} gains, got {len(gains)}")
    if queries.controller_named(session, name) is not None:
        raise NameTaken(f"a controller named {name!r} exists")
    row = Controller(
        name=name,
        description=description,
        source="user",
        gains=[float(g) for g in gains],
        owner_key_id=owner_key_id,
    )
    session.add(row)
    session.flush()
    return row


def controller_from_trial(
    session: Session, *, study_id: int, number: int, name: str | None, description: str,
    owner_key_id: int | None
) -> Controller:
    """Store the gains of trial ``number`` of a study as a controller (e.g. a point of its front).

    The controller keeps ``study_id`` and ``trial_id``, so flying it on the study's scenario
    with the trial's seed (``hushtune evaluate --scenario-of study:ID --trial N``) repeats the
    trial bit for bit. Its name defaults to ``study-<id>-trial-<number>``.

    Raises:
        FieldError: naming ``number`` (no such trial, or not complete) or ``name``.
        NameTaken: the name is taken.
    """
    from sqlalchemy import select

    from services.store.models import Trial

    trial = session.scalar(select(Trial).where(Trial.study_id == study_id, Trial.number == number))
    if trial is None or trial.status != "complete":
        what = "no trial" if trial is None else f"trial {number} is {trial.status}, not complete;"
        raise FieldError("number", f"{what} {number} in study {study_id}" if trial is None else what)
    name = name or f"study-{study_id}-trial-{number}"
    row = create_controller(session, name=name, description=description, gains=trial.gains,
                            owner_key_id=owner_key_id)
    row.study_id, row.trial_id, row.cost = study_id, trial.id, trial.cost
    return row


def delete_controller(session: Session, controller_id: int) -> None:
    """Delete a controller and its evaluations.

    Raises:
        ConflictError: it is the best controller of a study (delete the study first) or an
            evaluation of it is running.
        NotFoundError: no such controller.
    """
    if queries.study_using_controller(session, controller_id) is not None:
        raise ConflictError("this controller is the best of a study; delete the study first")
    if queries.running_evaluation_of(session, controller_id) is not None:
        raise ConflictError(f"an evaluation of this controller is {EvaluationStatus.RUNNING}")
    row = queries.get_controller(session, controller_id)
    if row is None:
        raise NotFoundError(f"controller {controller_id} not found")
    session.query(ControllerEvaluation).filter(ControllerEvaluation.controller_id == controller_id).delete()
    session.delete(row)


def set_controller_note(session: Session, controller_id: int, note: str) -> Controller:
    """Replace a controller's note.

    Raises:
        FieldError: naming ``note`` (:func:`services.studies.spec.check_note`).
        NotFoundError: no such controller.
    """
    from services.studies.spec import check_note

    check_note(note)
    row = queries.get_controller(session, controller_id)
    if row is None:
        raise NotFoundError(f"controller {controller_id} not found")
    row.note = note
    return row


def save_ziegler_nichols(session: Session, gains: Sequence[float], description: str = "") -> Controller:
    """Store (or replace) the automated Ziegler-Nichols gains as controller ``ziegler-nichols``.

    Studies created earlier keep their own copy of the warm start (``studies.warm_start_gains``),
    so replacing the gains never changes a stored study.
    """
    row = queries.ziegler_nichols_controller(session)
    if row is None:
        row = Controller(name=ZIEGLER_NICHOLS_CONTROLLER, source="ziegler-nichols")
        session.add(row)
    row.gains = [float(g) for g in gains]
    row.description = (
        description or "Automated Ziegler-Nichols gains (ultimate gain per loop, inner to outer)."
    )
    session.flush()
    return row


def ensure_ziegler_nichols(store: Store) -> list[float]:
    """The stored automated Ziegler-Nichols gains, computing and storing them once if absent.

    The procedure runs outside any transaction (it flies hundreds of simulations) and at most once
    per process at a time; a concurrent process that stored them first wins (the unique name).
    """
    with store.transaction() as session:
        row = queries.ziegler_nichols_controller(session)
    if row is not None:
        return [float(g) for g in row.gains]
    with _ZN_LOCK:
        with store.transaction() as session:
            row = queries.ziegler_nichols_controller(session)
        if row is not None:
            return [float(g) for g in row.gains]
        from services.baseline.ziegler_nichols import ziegler_nichols

        gains = [float(g) for g in ziegler_nichols().gains]
        try:
            with store.transaction(write=True) as session:
                if queries.ziegler_nichols_controller(session) is None:
                    save_ziegler_nichols(session, gains)
        except StoreError as exc:  # another process stored the same (deterministic) gains first
            log.info("storing the Ziegler-Nichols controller skipped: %s", exc)
        with store.transaction() as session:
            row = queries.ziegler_nichols_controller(session)
        assert row is not None
        return [float(g) for g in row.gains]


def prepare_warm_starts(store: Store, specs: Sequence[Any]) -> None:
    """Store what the specs' warm starts need before the write transaction that creates them.

    Today that is the automated Ziegler-Nichols controller (:func:`ensure_ziegler_nichols`) for a
    ``"ziegler-nichols"`` warm start; other warm starts resolve inside the transaction.
    """
    if needs_preparation(specs):
        ensure_ziegler_nichols(store)


def needs_preparation(specs: Sequence[Any]) -> bool:
    """Whether :func:`prepare_warm_starts` may run a procedure (seconds) for these specs."""
    return any(getattr(spec, "warm_start", None) == "ziegler-nichols" for spec in specs)
