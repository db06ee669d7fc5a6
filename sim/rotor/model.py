"""The one rotor interface the simulator sees, and the switch between its implementations.

`RotorModel.forces(rpm, v_inf) -> (T [N], Q [N m], P [W])` over broadcasting
numpy arrays; `v_inf` is the axial climb inflow through the disc relative to
the air [m/s] (docs/contracts.md, Rotor). Implementations: `BemtRotor`
(exact, slow), `SurrogateRotor` (numpy MLP, default), `TableRotor` (bilinear
on a `RotorTable`).
"""

from __future__ import annotations

from typing import Literal, Protocol, runtime_checkable

from sim.rotor._types import Forces, Operand

RotorKind = Literal["bemt", "surrogate", "table"]
ROTOR_KINDS: tuple[str, ...] = ("bemt", "surrogate", "table")


@runtime_checkable
class RotorModel(Protocol):
    """Rotor forces as a function of speed and axial inflow."""

    kind: str

    def forces(
        self, rpm: Operand, v_inf: Operand
    ) -> Forces:
        """Thrust T [N], torque Q [N m], power P = Q omega [W], broadcast over the inputs."""
        ...


def load_rotor_model(kind: str = "surrogate") -> RotorModel:
    """Build the default-geometry rotor model of the given kind.

    Args:
        kind: "bemt", "surrogate" (default) or "table" (the default table, built
            from the surrogate).

    Raises:
        ValueError: for an unknown kind.
    """
    if kind == "bemt":
        from sim.rotor.bemt import BemtRotor

        return BemtRotor()
    if kind == "surrogate":
        from sim.rotor.surrogate import SurrogateRotor

        return SurrogateRotor()
    if kind == "table":
        from sim.rotor.table import TableRotor

        return TableRotor()
    raise ValueError(f"kind: must be one of {list(ROTOR_KINDS)}, got {kind!r}")
