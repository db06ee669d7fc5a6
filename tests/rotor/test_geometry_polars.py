"""Geometry file, overrides, and the 360-degree polars."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sim.rotor import load_geometry
from sim.rotor.polars import AIRFOIL_DIR, load_polars, read_aerodyn


def test_geometry_matches_paper_table_e8() -> None:
    g = load_geometry()
    assert g.blades == 2 and g.diameter == pytest.approx(0.6) and g.hub_radius == pytest.approx(0.02)
    assert len(g.stations) == 8  # "BEMT number of sections 8"
    assert g.rho == pytest.approx(1.225)


def test_tip_radius_override_scales_stations() -> None:
    g = load_geometry(tip_radius=0.36)
    base = load_geometry()
    np.testing.assert_allclose(np.array(g.stations) / np.array(base.stations), 1.2)
    assert g.chord == base.chord


@pytest.mark.parametrize(
    ("kw", "word"),
    [({"tip_radius": -1.0}, "tip_radius"), ({"hub_radius": 0.5}, "hub_radius"), ({"blades": 0}, "blades"),
     ({"chord_scale": math.nan}, "chord_scale"), ({"colour": 1}, "unknown")],
)
def test_bad_overrides_raise(kw: dict, word: str) -> None:
    with pytest.raises(ValueError, match=word):
        load_geometry(**kw)


def test_aerodyn_files_cover_360_degrees() -> None:
    for path in sorted(AIRFOIL_DIR.glob("*.dat")):
        alpha, _, cd = read_aerodyn(path)
        assert alpha[0] == -180 and alpha[-1] == 180
        assert np.all(cd > 0)


def test_polar_interpolation_hits_the_data_and_wraps() -> None:
    pt = load_polars(("NACA_4412",))
    alpha, cl, cd = read_aerodyn(AIRFOIL_DIR / "NACA_4412.dat")
    sel = np.abs(alpha) <= 20
    c_l, c_d = pt.coefficients("NACA_4412", np.radians(alpha[sel]))
    np.testing.assert_allclose(c_l, cl[sel], atol=1e-9)
    np.testing.assert_allclose(c_d, cd[sel], atol=1e-9)
    a = np.radians(7.3)
    cl_of = lambda x: float(pt.coefficients("NACA_4412", x)[0])  # noqa: E731
    assert cl_of(a + 2 * math.pi) == pytest.approx(cl_of(a))
    # thin-airfoil lift slope ~2 pi per rad, reduced at Re = 1e5
    slope = (cl_of(np.radians(4.0)) - cl_of(0.0)) / np.radians(4)
    assert 0.7 * 2 * math.pi < slope < 1.1 * 2 * math.pi
    with pytest.raises(ValueError, match="name"):
        pt.coefficients("NACA_0000", 0.0)
