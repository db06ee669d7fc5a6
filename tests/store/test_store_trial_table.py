"""The trial table's reads (sort by any column, filters, pages, the export stream) on SQLite and PostgreSQL.

Independent truth: the same rows sorted and filtered in Python with the documented order
(values ascending, or descending with ties by number descending; trials without a value last, by
number).
"""

from __future__ import annotations

import random
from typing import Any

import pytest

from hushtune.names import TERM_NAMES
from services.store import Store, queries
from services.store.models import TRIAL_SORT_COLUMNS, Study, Trial
from services.store.queries import TRIAL_SORT_KEYS, TrialFilter

REASONS = ("attitude_divergence", "no_movement", "altitude_divergence")  # kernel names (ABORT_NAMES)


def _trials(n: int) -> list[dict[str, Any]]:
    """Rows with ties (costs on a coarse grid), unfinished and failed trials and abort reasons."""
    rng = random.Random(3)
    out = []
    for i in range(n):
        status = rng.choice(["complete"] * 6 + ["failed", "pending", "running"])
        cost = float(rng.randrange(20)) if status in ("complete", "failed") else None
        terms = {t: (float(rng.randrange(4)) if status == "complete" else None) for t in TERM_NAMES}
        reason = rng.choice([None, None, *REASONS]) if status == "complete" else None
        out.append(
            {
                "number": i,
                "status": status,
                "cost": cost,
                "abort_reason": reason,
                "error": "worker lost: Attitude" if status in ("failed", "running") and i % 2 else None,
                "elapsed_s": float(i // 3) if cost is not None else None,
                **terms,
            }
        )
    return out


def _fill(store: Store, rows: list[dict[str, Any]]) -> int:
    with store.transaction(write=True) as s:
        st = Study(name="t", algorithm="random", spec={}, scenario={}, scenario_key="k", seed=0, batch_size=1)
        st.n_complete = sum(r["status"] == "complete" for r in rows)
        st.n_failed = sum(r["status"] == "failed" for r in rows)
        s.add(st)
        s.flush()
        s.add_all(Trial(study_id=st.id, generation=0, gains=[0.5] * 15, seed=0, **r) for r in rows)
        return st.id


def _reference(rows: list[dict[str, Any]], sort: str, keep: Any = lambda r: True) -> list[int]:
    name, desc = sort.lstrip("-"), sort.startswith("-")
    chosen = [r for r in rows if keep(r)]
    valued = sorted(
        (r for r in chosen if r[name] is not None), key=lambda r: (r[name], r["number"]), reverse=desc
    )
    rest = sorted((r for r in chosen if r[name] is None), key=lambda r: r["number"])
    return [r["number"] for r in valued + rest]


def test_every_sort_key_pages_like_the_reference(store: Store) -> None:
    rows = _trials(230)
    sid = _fill(store, rows)
    assert set(TRIAL_SORT_KEYS) == {f"{s}{c}" for c in ("number", *TRIAL_SORT_COLUMNS) for s in ("", "-")}
    with store.transaction() as s:
        for sort in TRIAL_SORT_KEYS:
            want = _reference(rows, sort)
            pages = [
                r.number
                for off in range(0, 240, 37)
                for r in queries.list_trials(s, sid, fields=("number",), sort=sort, limit=37, offset=off)
            ]
            assert pages == want, sort
            # Given the count, back-half pages are read from the far end of the index: same rows.
            for limit in (37, 50, 230):
                counted = [
                    r.number
                    for off in range(0, 240, limit)
                    for r in queries.list_trials(
                        s, sid, fields=("number",), sort=sort, limit=limit, offset=off, total=len(rows)
                    )
                ]
                assert counted == want, (sort, limit)
            streamed = [
                r.number for r in queries.iter_trials(s, sid, fields=("number",), sort=sort, chunk=16)
            ]
            assert streamed == want, sort
        assert queries.list_trials(s, sid, sort="-cost", offset=230) == []


def test_filters_and_their_counts(store: Store) -> None:
    rows = _trials(300)
    sid = _fill(store, rows)
    cases: list[tuple[TrialFilter, Any]] = [
        (TrialFilter(status="complete"), lambda r: r["status"] == "complete"),
        (TrialFilter(aborted=True), lambda r: r["abort_reason"] is not None),
        (
            TrialFilter(status="complete", aborted=False),
            lambda r: r["status"] == "complete" and not r["abort_reason"],
        ),
        (TrialFilter(cost_min=5, cost_max=9), lambda r: r["cost"] is not None and 5 <= r["cost"] <= 9),
        (TrialFilter(cost_max=3), lambda r: r["cost"] is not None and r["cost"] <= 3),
        # Case-insensitive, in the abort reason or the error of a failed trial (a running one's is not final).
        (
            TrialFilter(reason="ATTITUDE"),
            lambda r: (
                "attitude" in (r["abort_reason"] or "")
                or (r["status"] == "failed" and "attitude" in (r["error"] or "").lower())
            ),
        ),
        (TrialFilter(reason="lost"), lambda r: r["status"] == "failed" and r["error"] is not None),
        (
            TrialFilter(reason="altitude_div", cost_min=10),
            lambda r: "altitude_div" in (r["abort_reason"] or "").lower() and r["cost"] >= 10,
        ),
        (TrialFilter(reason="%"), lambda r: False),  # LIKE wildcards are text, not patterns
    ]
    with store.transaction() as s:
        for filt, keep in cases:
            for sort in ("number", "-cost", "noise", "-abort_reason"):
                got = [
                    r.number
                    for r in queries.list_trials(
                        s, sid, fields=("number",), sort=sort, filters=filt, limit=1000
                    )
                ]
                assert got == _reference(rows, sort, keep), (filt, sort)
                want = _reference(rows, sort, keep)
                paged = [
                    r.number
                    for off in range(0, len(want) + 7, 7)
                    for r in queries.list_trials(
                        s,
                        sid,
                        fields=("number",),
                        sort=sort,
                        filters=filt,
                        limit=7,
                        offset=off,
                        total=len(want),
                    )
                ]
                assert paged == want, ("counted pages", filt, sort)
            assert queries.count_matching(s, sid, filt) == len(_reference(rows, "number", keep)), filt
        assert queries.count_matching(s, sid, TrialFilter()) == 300
        assert queries.count_matching(s, sid + 99, TrialFilter(aborted=True)) is None
    with pytest.raises(ValueError, match="sort"):
        queries._sort_parts("speed")
