"""The `work` clock: counted work, so a seeded run ends the same way however fast the machine."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import pytest

from workers import work
from workers.bench.explore import Cell, run_cell
from workers.explore.context import Clock, clock_named
from workers.sim.world import SimWorld


def test_work_is_what_was_charged_at_its_cost() -> None:
    before, counted = work.work_seconds(), work.counts().get("sample", 0.0)
    work.charge("sample", 3)
    assert work.work_seconds() - before == pytest.approx(3 * work.COSTS["sample"])
    assert work.counts()["sample"] == counted + 3
    with pytest.raises(KeyError):
        work.charge("daydream")


def test_work_does_not_pass_while_the_run_waits() -> None:
    clock = Clock(clock_named("work"))
    time.sleep(0.2)
    assert clock.elapsed() == 0.0


def _busy(seconds: float) -> None:
    t = time.process_time()
    while time.process_time() - t < seconds:
        pass


@pytest.mark.sim
def test_a_seeded_run_does_the_same_work_on_a_slower_machine(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """(e) OFL seed 2 (learned in 23 work-s) for 4 work-seconds, then again with every skill
    100 ms slower in CPU time: the same iterations, planner calls and simulated time. On the CPU
    clock the slow run does less than that counted work: its skills alone would take longer than
    the budget before it had executed as many as the work run (80)."""

    def row(clock: str) -> dict[str, Any]:
        return run_cell(Cell("e", "OFL", 2), 4.0, str(tmp_path), clock=clock)

    fast = row("work")
    execute = SimWorld.execute

    def slow_execute(self: SimWorld, *args: Any, **kwargs: Any) -> Any:
        _busy(0.1)
        return execute(self, *args, **kwargs)

    monkeypatch.setattr(SimWorld, "execute", slow_execute)
    slow = row("work")
    cpu_slow = row("cpu")
    assert fast["status"] == slow["status"] == "not_learned"
    for key in ("iterations", "planner_calls", "sim_time_s"):
        assert fast[key] == slow[key], key
    assert fast["iterations"] > 3
    assert cpu_slow["sim_time_s"] < fast["sim_time_s"]
    assert cpu_slow["iterations"] < fast["iterations"]
