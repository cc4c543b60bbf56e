"""A goal's run as its runner gets it: the set-up is frozen and built by keyword, the log is
written only through its methods and hands out copies."""

from __future__ import annotations

import dataclasses

import pytest

from domains_store.model import Atom, GoalRecord, Literal
from workers.explore.goal_setup import PHASE_KEYS, GoalRunLog, GoalRunSetup


def _record(obj: str, variant: str = "") -> GoalRecord:
    return GoalRecord((Literal(Atom("inside", ("container1", obj))),), variant)


def test_the_setup_is_frozen_and_built_by_keyword_only() -> None:
    params = dataclasses.fields(GoalRunSetup)
    assert all(f.kw_only for f in params)
    assert GoalRunSetup.__dataclass_params__.frozen  # type: ignore[attr-defined]
    with pytest.raises(TypeError):
        GoalRunSetup(*([None] * len(params)))  # type: ignore[misc]


def test_the_log_begins_with_the_case_and_adds_counts_rounded() -> None:
    log = GoalRunLog("C2")
    log.add_counts({"iterations": 3, "explore_time_s": 0.123456})
    log.add_counts({"iterations": 2, "explore_time_s": 0.1})
    log.set_metrics({"time_to_success_s": 1.5})
    assert log.metrics == {
        "case": 2,
        "iterations": 5,
        "explore_time_s": 0.2235,
        "time_to_success_s": 1.5,
    }
    assert list(log.metrics) == ["case", "iterations", "explore_time_s", "time_to_success_s"]
    assert GoalRunLog("C1").metrics == {"case": 1}


def test_readers_get_copies() -> None:
    log = GoalRunLog("C1")
    log.add_phases([{"phase": "radius-0.1", "iterations": 4, "samples": 9}])
    log.record_checks([{"goal": "(inside container1 cube1)", "ok": True}])
    log.metrics["case"] = 7
    log.phases.clear()
    log.phases[:0] = [{"phase": "x"}]
    log.checks.clear()
    assert log.metrics == {"case": 1}
    assert log.phases == [{"phase": "radius-0.1", "iterations": 4}]
    assert set(log.phases[0]) <= set(PHASE_KEYS)
    assert log.checks == [{"goal": "(inside container1 cube1)", "ok": True}]


def test_rejections_are_counted_and_the_first_reasons_kept() -> None:
    log = GoalRunLog("C1")
    for n in range(GoalRunLog.MAX_REJECTIONS + 2):
        log.record_rejection(f"reason {n}")
    log.record_rejection(None)
    assert log.metrics["candidates_rejected"] == GoalRunLog.MAX_REJECTIONS + 3
    assert log.rejections == tuple(f"reason {n}" for n in range(GoalRunLog.MAX_REJECTIONS))


def test_dropped_records_are_protected_no_longer_and_the_order_is_kept() -> None:
    records = [_record("cube1"), _record("duck"), _record("lego"), _record("duck", "d-duck")]
    log = GoalRunLog("C1")
    assert log.protected(records) == records
    log.drop_record(_record("duck"))
    log.drop_record(_record("duck"))
    assert log.protected(records) == [records[0], records[2], records[3]]
