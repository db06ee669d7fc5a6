"""Mass breakdown of a Matrice 300-class quadrotor at the paper's size: inertia and rotor inertia.

The realistic physics preset (``docs/physics-realistic.md``) takes its inertia from the parts a
5.2 kg, 0.6 m-rotor quadrotor is made of, instead of the paper's 3.8e-3 kg m^2. Each part is a
point mass, a slender rod or a solid box with its centre in body axes (x forward to rotor 1,
y to rotor 4, z up; arm l = 0.32 m); the parallel-axis theorem moves each about the vehicle's
centre of mass. Masses follow the DJI Matrice 300 RTK's split (two TB60 batteries of 1.35 kg
each, motor-and-prop sets of about 0.35 kg, folding carbon arms, landing gear) scaled to the
paper's 5.2 kg; see the doc for the sources and the numbers this gives.

Notes:
    Pure functions over constants, no numba: the preset stores the numbers they give (rounded),
    and ``tests/sim/test_realistic.py`` recomputes them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

ARM_M = 0.32
"""Centre-to-rotor-axis distance of the paper's vehicle [m] (Table E.8)."""


@dataclass(frozen=True)
class Part:
    """One part of the airframe.

    Attributes:
        name: what it is.
        mass_kg: its mass [kg].
        centre_m: its centre in body axes (x, y, z) [m].
        size_m: box edges (x, y, z) [m]; a rod has two zero edges; a point mass three.
    """

    name: str
    mass_kg: float
    centre_m: tuple[float, float, float]
    size_m: tuple[float, float, float] = (0.0, 0.0, 0.0)


def _rotor_positions() -> list[tuple[float, float]]:
    """(x, y) of rotors 1-4: +x, -y, -x, +y (physics.md, rotor numbering)."""
    return [(ARM_M, 0.0), (0.0, -ARM_M), (-ARM_M, 0.0), (0.0, ARM_M)]


def _arm(i: int, x: float, y: float) -> Part:
    """A carbon arm tube from r = 0.08 m to the motor: a rod along its own direction."""
    r_in = 0.08
    length = ARM_M - r_in
    mid = (r_in + ARM_M) / 2.0 / ARM_M
    size = (length, 0.0, 0.0) if y == 0.0 else (0.0, length, 0.0)
    return Part(f"arm {i}", 0.12, (x * mid, y * mid, 0.0), size)


def parts() -> list[Part]:
    """The breakdown (5.2 kg in all): 4 motors, 4 propellers, 4 arms, centre body, batteries, gear."""
    out: list[Part] = []
    for i, (x, y) in enumerate(_rotor_positions(), start=1):
        out.append(Part(f"motor {i}", 0.28, (x, y, 0.03), (0.08, 0.08, 0.04)))
        out.append(Part(f"propeller {i}", 0.055, (x, y, 0.07), (0.0, 0.0, 0.0)))
        out.append(_arm(i, x, y))
    out.append(Part("centre body (frame, avionics, GNSS, gimbal port)", 1.30, (0.0, 0.0, 0.0),
                    (0.22, 0.22, 0.10)))
    out.append(Part("batteries (2 x 0.9 kg)", 1.80, (0.0, 0.0, 0.02), (0.16, 0.16, 0.08)))
    out.append(Part("landing gear (two skids)", 0.14, (0.0, 0.12, -0.15), (0.30, 0.0, 0.0)))
    out.append(Part("landing gear (two skids)", 0.14, (0.0, -0.12, -0.15), (0.30, 0.0, 0.0)))
    return out


def _own_inertia(p: Part) -> np.ndarray:
    """Diagonal inertia of a part about its own centre [kg m^2] (box formula; a rod or point is a limit)."""
    a, b, c = p.size_m
    m = p.mass_kg
    return np.array([m * (b * b + c * c), m * (a * a + c * c), m * (a * a + b * b)]) / 12.0


def mass_kg() -> float:
    """Total mass of the breakdown [kg]."""
    return float(sum(p.mass_kg for p in parts()))


def inertia_kg_m2() -> tuple[float, float, float]:
    """(I_x, I_y, I_z) about the centre of mass [kg m^2] (products of inertia vanish by symmetry)."""
    ps = parts()
    m = np.array([p.mass_kg for p in ps])
    c = np.array([p.centre_m for p in ps])
    cg = (m[:, None] * c).sum(axis=0) / m.sum()
    d = c - cg
    total = np.zeros(3)
    for p, (dx, dy, dz) in zip(ps, d, strict=True):
        shift = np.array([dy * dy + dz * dz, dx * dx + dz * dz, dx * dx + dy * dy])
        total += _own_inertia(p) + p.mass_kg * shift
    return float(total[0]), float(total[1]), float(total[2])


PROP_MASS_KG = 0.055
PROP_RADIUS_M = 0.30
MOTOR_BELL_MASS_KG = 0.09
MOTOR_BELL_RADIUS_M = 0.04


def rotor_inertia_kg_m2() -> float:
    """J_r of propeller plus motor bell [kg m^2]: two blades as rods hub to tip, the bell as a ring."""
    return PROP_MASS_KG * PROP_RADIUS_M**2 / 3.0 + MOTOR_BELL_MASS_KG * MOTOR_BELL_RADIUS_M**2
