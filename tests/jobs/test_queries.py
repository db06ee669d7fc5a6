"""Creating an evaluation writes it and one queued flight per seed together; reads are plain values."""

from __future__ import annotations

import pytest
from sqlalchemy import func, select

from hushtune.errors import FieldError, NotFoundError
from hushtune.names import EvaluationStatus
from services.jobs import queries
from services.store import Store
from services.store.models import ControllerEvaluation, Flight
from services.studies.spec import TurbulenceSpec
from tests.jobs.conftest import add_controller


def test_create_writes_the_evaluation_and_a_flight_per_seed(store: Store) -> None:
    cid = add_controller(store)
    with store.transaction(write=True) as s:
        view = queries.create_evaluation(
            s, cid, mission="unseen_test", turbulence=TurbulenceSpec(enabled=True), seeds=[7, 3, 11]
        )
    assert view.status == EvaluationStatus.QUEUED and view.seeds == [7, 3, 11] and view.per_seed == []
    assert view.mission == "unseen_test" and view.turbulence is True and view.cost is None
    with store.transaction() as s:
        row = s.get(ControllerEvaluation, view.id)
        assert row is not None and row.seed == 7 and row.scenario["turbulence"]["enabled"] is True
        flights = s.execute(
            select(Flight.number, Flight.seed, Flight.status, Flight.attempts).where(
                Flight.evaluation_id == view.id
            )
        ).all()
    assert sorted(tuple(f) for f in flights) == [
        (0, 7, "queued", 0),
        (1, 3, "queued", 0),
        (2, 11, "queued", 0),
    ]


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"mission": "atlantis"}, "mission"),
        ({"seeds": []}, "seeds"),
        ({"seeds": [1, 1]}, "seeds"),
        ({"seeds": [-1]}, "seeds.0"),
        ({"seeds": list(range(17))}, "seeds"),
    ],
)
def test_bad_requests_name_the_field_and_write_nothing(store: Store, kwargs: dict, field: str) -> None:
    cid = add_controller(store)
    with pytest.raises(FieldError) as err, store.transaction(write=True) as s:
        queries.create_evaluation(s, cid, **kwargs)
    assert err.value.field == field
    with store.transaction() as s:
        assert s.scalar(select(func.count()).select_from(ControllerEvaluation)) == 0
        assert s.scalar(select(func.count()).select_from(Flight)) == 0


def test_missing_controller_and_evaluation_are_not_found(store: Store) -> None:
    with pytest.raises(NotFoundError), store.transaction(write=True) as s:
        queries.create_evaluation(s, 999)
    with pytest.raises(NotFoundError), store.transaction() as s:
        queries.get_evaluation(s, 999)
    with pytest.raises(NotFoundError), store.transaction() as s:
        queries.list_evaluations(s, 999, 10, 0)


def test_list_is_newest_first_with_the_total(store: Store) -> None:
    cid = add_controller(store)
    with store.transaction(write=True) as s:
        ids = [queries.create_evaluation(s, cid, seeds=[k]).id for k in range(3)]
    with store.transaction() as s:
        views, count = queries.list_evaluations(s, cid, 2, 0)
    assert count == 3 and [v.id for v in views] == ids[::-1][:2]


def test_flights_go_with_their_evaluation(store: Store) -> None:
    from services.store.models import Controller

    cid = add_controller(store)
    with store.transaction(write=True) as s:
        queries.create_evaluation(s, cid, seeds=[1, 2])
    with store.transaction(write=True) as s:  # a bulk delete, as the controllers service does
        s.query(ControllerEvaluation).filter(ControllerEvaluation.controller_id == cid).delete()
        s.query(Controller).filter(Controller.id == cid).delete()
    with store.transaction() as s:
        assert s.scalar(select(func.count()).select_from(Flight)) == 0
