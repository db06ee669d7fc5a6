"""`/algorithms`: the optimizers a study may use, with their default settings."""

from __future__ import annotations

from fastapi import APIRouter

from api.deps import AuthFirstRoute, ReadKey
from api.schemas.algorithms import AlgorithmPublic, AlgorithmsPublic
from services.optimizers import describe_algorithms

router = APIRouter(prefix="/algorithms", tags=["algorithms"], route_class=AuthFirstRoute)


@router.get("", response_model=AlgorithmsPublic)
def list_algorithms(principal: ReadKey) -> AlgorithmsPublic:
    """Every algorithm of `StudySpec.algorithm`, in the optimizer registry's order."""
    return AlgorithmsPublic(data=[AlgorithmPublic(**a) for a in describe_algorithms()])
