"""The unit-box transform, log scaling, presets (checked against the packaged asset)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from services.optimizers import box as boxmod
from services.optimizers.box import make_box, parse_bounds, preset_box

ASSET = Path(__file__).resolve().parents[2] / "sim" / "assets" / "gains_and_bounds.json"


def test_presets_match_the_asset() -> None:
    ref = json.loads(ASSET.read_text())
    names = ref["vector_order"]
    assert list(boxmod.GAIN_NAMES) == names
    b = preset_box("bounded")
    assert b.lower.tolist() == [ref["bounded_search_box"][n][0] for n in names]
    assert b.upper.tolist() == [ref["bounded_search_box"][n][1] for n in names]
    w = preset_box("wide")
    assert np.all(w.lower == ref["wide_search_box"]["all_gains"][0])
    assert np.all(w.upper == ref["wide_search_box"]["all_gains"][1])
    manual = ref["manual_ziegler_nichols"]
    loops = ("pos", "alt", "att", "hsp", "vsp")
    assert list(boxmod.MANUAL_GAINS) == [v for loop in loops for v in manual[loop]]


@pytest.mark.parametrize("log", [False, True])
def test_unit_map_ends_monotone_and_inverse(log: bool) -> None:
    b = make_box([0.0, 1e-6, -2.0], [1e5, 400.0, 3.0], log=[log, log, False])
    u = np.linspace(0, 1, 101)[:, None].repeat(3, 1)
    x = b.from_unit(u)
    assert np.array_equal(x[0], b.lower) and np.allclose(x[-1], b.upper, rtol=1e-12)
    assert np.all(np.diff(x, axis=0) > 0)
    assert np.allclose(b.to_unit(x), u, atol=1e-12)


def test_log_scale_spends_half_the_unit_range_on_the_lowest_decades() -> None:
    b = make_box(0.0, 1e5, log=True, dim=1)
    # with knee c = 10 (1e-4 of the span): x(0.5) = c * (sqrt(1 + 1e4) - 1) ~ 990
    assert b.from_unit(np.array([[0.5]]))[0, 0] == pytest.approx(10 * (np.sqrt(1 + 1e4) - 1), rel=1e-9)


def test_parse_bounds_forms_and_errors() -> None:
    assert parse_bounds("bounded", 15).dim == 15
    assert parse_bounds({"preset": "wide", "log": True}, 15).log.all()
    assert parse_bounds((0.0, [1.0, 2.0]), 2).upper.tolist() == [1.0, 2.0]
    with pytest.raises(ValueError, match="bounds: unknown preset"):
        parse_bounds("tight", 15)
    with pytest.raises(ValueError, match="dim=3"):
        parse_bounds("bounded", 3)
    with pytest.raises(ValueError, match=r"bounds\.upper"):
        parse_bounds({"lower": [0, 0], "upper": [1, np.inf]}, 2)
    with pytest.raises(ValueError, match=r"bounds\.log"):
        make_box([0, 0], [1, 1], log=[True, False, True])
