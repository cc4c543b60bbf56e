"""What a budget counts: wall seconds, or the CPU seconds of the run and its planner."""

from __future__ import annotations

import subprocess
import sys
from collections.abc import Iterator

import pytest

from domains_store.defaults import BUDGET_CLOCKS
from tests.workers.explore.helpers import damaged
from workers.explore import context
from workers.explore.api import GoalRequest, run_goal
from workers.explore.context import CLOCKS, Clock, clock_named, cpu_seconds
from workers.planning import make_planner


def test_the_clock_names_are_the_defaults_table() -> None:
    assert tuple(CLOCKS) == BUDGET_CLOCKS
    with pytest.raises(ValueError, match="known: wall, cpu"):
        clock_named("sundial")


def test_cpu_seconds_do_not_pass_while_the_run_waits() -> None:
    # in a process of its own: the suite's process has threads of other tests (a session
    # client's reconciler) whose work its CPU clock would count
    code = (
        "import time\n"
        "from workers.explore.context import Clock, cpu_seconds\n"
        "wall, cpu = Clock(), Clock(cpu_seconds)\n"
        "time.sleep(0.3)\n"
        "print(wall.elapsed(), cpu.elapsed())\n"
    )
    out = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, text=True)
    wall, cpu = (float(x) for x in out.stdout.split())
    assert wall >= 0.3
    assert cpu < 0.15, "sleeping is no work"


def test_cpu_seconds_count_the_children_that_ended() -> None:
    """The planner runs as a child process: its work counts once it has ended."""
    cpu = Clock(cpu_seconds)
    busy = "import time\nt = time.process_time()\nwhile time.process_time() - t < 0.4: pass"
    subprocess.run([sys.executable, "-c", busy], check=True)
    assert cpu.elapsed() >= 0.35


@pytest.fixture
def planner() -> Iterator[object]:
    p = make_planner()
    yield p
    p.close()


def test_a_goals_budget_runs_on_the_clock_it_names(
    planner: object, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The same goal learned on the CPU clock; on a clock on which a minute passes per reading,
    the budget is gone before the first sample."""
    world, kb, goal, _, _ = damaged(
        "blocks-strips-typed", 1, "stack", "on", "(on d c) (on c b) (on b a)"
    )
    request = GoalRequest(goal, budget_s=60, seed=0, l_max=2, clock="cpu")
    out = run_goal(kb, world, request, planner=planner)  # type: ignore[arg-type]
    assert out.status == "learned", out.message
    ticks = iter(range(0, 10**9, 60))
    monkeypatch.setitem(context.CLOCKS, "cpu", lambda: float(next(ticks)))
    starved = run_goal(kb, world, request, planner=planner)  # type: ignore[arg-type]
    assert starved.status == "not_learned"
    assert starved.metrics.get("iterations", 0) == 0
