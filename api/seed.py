"""Preloaded rows: the two paper missions and the manual Ziegler-Nichols controller.

Idempotent and safe when several API processes start at once: a row already present (or inserted by
a concurrent process, seen as a store error on the unique name) is left as it is.
"""

from __future__ import annotations

import logging

from sqlalchemy import select

from services.store.db import Store, StoreError
from services.store.models import Controller, Mission

log = logging.getLogger("hushtune.api")

MANUAL_CONTROLLER = "manual-ziegler-nichols"


DESCRIPTIONS = {
    "training_composite": "Training mission of the paper (Figure 8): transits, climb, descents, hops.",
    "unseen_test": "Unseen test mission of the paper (Figure 8, Tables 6-7).",
}


def seed(store: Store) -> None:
    """Insert the builtin missions and controllers that are missing."""
    from sim.gains import named_gains
    from sim.missions import MISSION_NAMES, load_mission

    for name in MISSION_NAMES:
        mission = load_mission(name)
        _insert_if_missing(
            store,
            Mission,
            name,
            lambda m=mission: Mission(
                name=m.name,
                description=DESCRIPTIONS.get(m.name, ""),
                waypoints=m.to_dict()["waypoints"],
                builtin=True,
            ),
        )
    _insert_if_missing(
        store,
        Controller,
        MANUAL_CONTROLLER,
        lambda: Controller(
            name=MANUAL_CONTROLLER,
            description="The paper's manual Ziegler-Nichols gains (the baseline of Tables 4-7).",
            source="manual",
            gains=[float(v) for v in named_gains("manual")],
        ),
    )


def _insert_if_missing(store: Store, model: type, name: str, make) -> None:
    try:
        with store.transaction(write=True) as session:
            if session.scalar(select(model.id).where(model.name == name)) is None:
                session.add(make())
    except StoreError as exc:  # a concurrent starter won the race on the unique name
        log.info("seeding %s %r skipped: %s", model.__tablename__, name, exc)
