"""The paper preset reproduces the costs of the reference gain sets exactly (issue 12).

The numbers are what ``hushtune evaluate --gains G --mission M [--turbulence --seed 3] --json``
printed on ``main`` (commit 4ec03ea) before the realistic preset existed, with the scenario keys:
the preset may add a branch to the kernel, never move a paper figure by one bit.
"""

from __future__ import annotations

import numpy as np
import pytest

from sim.engine import evaluate
from sim.gains import named_gains
from sim.params import Scenario

PINNED = (
    ("companion-gwo", "training_composite", False, 659.1582018596599,
     "826232cedc350680c97253aed843e7cfe9409b1d4bc79815c90232860db03d9b"),
    ("companion-gwo", "training_composite", True, 664.3012134308591,
     "f4ab2f5d4679751ee6af4d076aa6637f93c5bc32ec3e2bbc2bce99adbb53a6d1"),
    ("companion-gwo", "unseen_test", False, 510.97813068634065,
     "1e4028bcaaa7e9b609c188ac57d907e8946bacf3caff46658577323dedd947bc"),
    ("companion-gwo", "unseen_test", True, 516.2364583960888,
     "9927dbe9b1fc7b36d6fb26b9736c02cf026c37361b79d8725834ef9f357ce0cf"),
    ("manual-damped", "training_composite", False, 174.36303000487854,
     "826232cedc350680c97253aed843e7cfe9409b1d4bc79815c90232860db03d9b"),
    ("manual-damped", "training_composite", True, 173.6256125902478,
     "f4ab2f5d4679751ee6af4d076aa6637f93c5bc32ec3e2bbc2bce99adbb53a6d1"),
    ("manual-damped", "unseen_test", False, 150.24344088948286,
     "1e4028bcaaa7e9b609c188ac57d907e8946bacf3caff46658577323dedd947bc"),
    ("manual-damped", "unseen_test", True, 149.5863726418923,
     "9927dbe9b1fc7b36d6fb26b9736c02cf026c37361b79d8725834ef9f357ce0cf"),
    ("manual", "training_composite", False, 220.78529381478918,
     "826232cedc350680c97253aed843e7cfe9409b1d4bc79815c90232860db03d9b"),
    ("manual", "training_composite", True, 219.7372616932949,
     "f4ab2f5d4679751ee6af4d076aa6637f93c5bc32ec3e2bbc2bce99adbb53a6d1"),
    ("manual", "unseen_test", False, 187.36282519727445,
     "1e4028bcaaa7e9b609c188ac57d907e8946bacf3caff46658577323dedd947bc"),
    ("manual", "unseen_test", True, 186.58568288092465,
     "9927dbe9b1fc7b36d6fb26b9736c02cf026c37361b79d8725834ef9f357ce0cf"),
)


@pytest.mark.parametrize(("mission", "turbulence"), [(m, t) for m in ("training_composite", "unseen_test")
                                                     for t in (False, True)])
def test_paper_preset_costs_are_todays_bit_for_bit(mission: str, turbulence: bool) -> None:
    rows = [r for r in PINNED if r[1] == mission and r[2] == turbulence]
    sc = Scenario.default(mission, turbulence=turbulence)
    assert sc.physics.preset == "paper"
    gains = np.stack([named_gains(r[0]) for r in rows])
    evs = evaluate(gains, sc, np.full(len(rows), 3, dtype=np.int64))
    assert [e.cost for e in evs] == [r[3] for r in rows]
    assert {sc.key()} == {r[4] for r in rows}
