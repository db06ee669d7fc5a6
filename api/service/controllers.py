"""Controller service functions: named gain sets, and the best of each completed study."""

from __future__ import annotations

from sqlalchemy import func, select, update

from api.deps import Principal
from api.errors import Conflict, NotFound
from api.gains import to_vector
from api.schemas.controllers import ControllerCreate
from services.store.db import Store, StoreError
from services.store.models import Controller, ControllerEvaluation, Study, Trial


def sync_study_controllers(store: Store) -> None:
    """Add the best controller of every completed study that has none yet.

    The scheduler stores it when a study ends; this catches studies finished by an older
    scheduler or by hand, so the listing is complete. Named `study-<id>-best`.
    """
    with store.transaction() as session:
        pending = session.execute(
            select(Study.id, Study.name, Study.best_trial_id, Study.owner_key_id).where(
                Study.status == "completed",
                Study.best_controller_id.is_(None),
                Study.best_trial_id.is_not(None),
            )
        ).all()
    for sid, sname, trial_id, owner in pending:
        try:
            with store.transaction(write=True) as session:
                trial = session.get(Trial, trial_id)
                if trial is None:
                    continue
                name = f"study-{sid}-best"
                existing = session.scalar(select(Controller).where(Controller.name == name))
                if existing is None:
                    existing = Controller(
                        name=name,
                        description=f"Best trial (#{trial.number}) of study {sid} ({sname}).",
                        source="study",
                        gains=list(trial.gains),
                        study_id=sid,
                        trial_id=trial.id,
                        cost=trial.cost,
                        owner_key_id=owner,
                    )
                    session.add(existing)
                    session.flush()
                session.execute(
                    update(Study)
                    .where(Study.id == sid, Study.best_controller_id.is_(None))
                    .values(best_controller_id=existing.id)
                )
        except StoreError:
            continue  # another process did it


def list_controllers(
    store: Store, source: str | None, limit: int, offset: int
) -> tuple[list[Controller], int]:
    sync_study_controllers(store)
    where = [Controller.source == source] if source else []
    with store.transaction() as session:
        count = session.scalar(select(func.count()).select_from(Controller).where(*where)) or 0
        rows = list(
            session.scalars(
                select(Controller).where(*where).order_by(Controller.id).limit(limit).offset(offset)
            )
        )
    return rows, int(count)


def get_controller(store: Store, controller_id: int) -> Controller:
    with store.transaction() as session:
        row = session.get(Controller, controller_id)
    if row is None:
        raise NotFound(f"controller {controller_id} not found")
    return row


def create_controller(store: Store, body: ControllerCreate, owner: Principal) -> Controller:
    """Store a user's gain set.

    Raises:
        Conflict: the name is taken.
    """
    with store.transaction(write=True) as session:
        if session.scalar(select(Controller.id).where(Controller.name == body.name)) is not None:
            raise Conflict(f"a controller named {body.name!r} exists", field="name")
        row = Controller(
            name=body.name,
            description=body.description,
            source="user",
            gains=to_vector(body.gains),
            owner_key_id=owner.key_id,
        )
        session.add(row)
        session.flush()
        return row


def delete_controller(store: Store, controller: Controller) -> None:
    """Delete a controller and its evaluations.

    Raises:
        Conflict: it is the best controller of a study (delete the study first) or an evaluation of
            it is running.
    """
    with store.transaction(write=True) as session:
        if session.scalar(select(Study.id).where(Study.best_controller_id == controller.id).limit(1)):
            raise Conflict("this controller is the best of a study; delete the study first")
        busy = session.scalar(
            select(ControllerEvaluation.id)
            .where(
                ControllerEvaluation.controller_id == controller.id, ControllerEvaluation.status == "running"
            )
            .limit(1)
        )
        if busy:
            raise Conflict("an evaluation of this controller is running")
        row = session.get(Controller, controller.id)
        if row is None:
            raise NotFound(f"controller {controller.id} not found")
        session.query(ControllerEvaluation).filter(
            ControllerEvaluation.controller_id == controller.id
        ).delete()
        session.delete(row)
