"""Measurement set and the two seeded splits."""

from __future__ import annotations

import numpy as np

from sim.acoustics.data import instant_split, load_emission_data, row_split


def test_data_shape() -> None:
    d = load_emission_data()
    assert d.n == 210 and d.lw_db.shape == (210, 63) and d.rpm.shape == (210, 4)
    assert np.bincount(d.instant).tolist() == [7] * 30
    assert d.is_hover.sum() == 105
    assert d.rpm.min() > 2460.0 and d.rpm.max() < 2951.0  # data span 2,470-2,950 RPM
    assert abs(d.reference_rpm.mean() - 2719.5) < 0.1  # the data's hover reference, not 2500


def _check_partition(s, n: int) -> None:
    allrows = np.concatenate([s.train, s.val, s.test])
    assert len(allrows) == n and len(np.unique(allrows)) == n


def test_row_split_sizes_and_seed() -> None:
    d = load_emission_data()
    s = row_split(d)
    assert (len(s.train), len(s.val), len(s.test)) == (147, 31, 32)
    _check_partition(s, d.n)
    assert np.array_equal(row_split(d).test, s.test)
    assert not np.array_equal(row_split(d, seed=1).test, s.test)


def test_instant_split_keeps_instants_together() -> None:
    d = load_emission_data()
    s = instant_split(d)
    assert (len(s.train), len(s.val), len(s.test)) == (147, 28, 35)
    _check_partition(s, d.n)
    sets = [set(d.instant[p]) for p in (s.train, s.val, s.test)]
    assert [len(x) for x in sets] == [21, 4, 5]
    assert not (sets[0] & sets[2]) and not (sets[0] & sets[1]) and not (sets[1] & sets[2])
