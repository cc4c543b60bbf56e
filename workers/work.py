"""The work a process has done, counted, not timed: the budget clock of exactly reproducible runs.

Wall and CPU seconds depend on the machine and on what else runs on it (a busy neighbour on
the same host makes the same simulation cost more CPU time), so a seeded exploration on a time
budget may stop at another iteration and end otherwise. The `work` clock counts instead what
the run does (physics steps, forward-kinematics evaluations, contact queries, saved states,
planner calls and the operators they ground, key-action samples, executed skills), each at
the CPU seconds it costs on the reference machine (`COSTS`, measured: docs/bench/work/). Its
"seconds" are then close to CPU seconds on that machine, and the same seed does the same work
and ends the same way on any machine, however loaded.

The counts are per process and only grow; a clock measures differences (`Clock.elapsed`).
"""

from __future__ import annotations

from collections import defaultdict

#: CPU seconds per unit of work on the reference machine (the project's 2-core VM, PyBullet
#: 3.2.7). Physics steps, contact queries and saved states from a profile of (d1) OFLA; the
#: planner's costs fitted to its CPU time in 14 grid cells; forward kinematics, samples and
#: skills fitted to the rest. On 16 cells of 6 scenarios and 5 methods the counted work, plus
#: 0.65 s of setting the scene up, is within 6 % of their CPU time (median; 14 % at most):
#: docs/bench/work/.
COSTS: dict[str, float] = {
    "physics_step": 2.8e-4,
    "fk": 1.0e-4,
    "contact_query": 7.0e-6,
    "save_state": 5.0e-3,
    "plan": 1.0e-3,
    "plan_operator": 1.9e-5,
    "plan_node": 1.1e-6,
    "planner_process": 1.1e-2,
    "sample": 3.5e-3,
    "skill": 1.2e-3,
}

_counts: defaultdict[str, float] = defaultdict(float)
_total = [0.0]


def charge(kind: str, units: float = 1.0) -> None:
    """Count `units` of work of `kind` (one of `COSTS`) as done by this process."""
    _counts[kind] += units
    _total[0] += COSTS[kind] * units


def work_seconds() -> float:
    """The work this process has done so far, in reference CPU seconds."""
    return _total[0]


def counts() -> dict[str, float]:
    """The units of work of each kind this process has done so far."""
    return dict(_counts)
