"""What a planner is given and what it returns."""

from __future__ import annotations

import enum
from dataclasses import dataclass, field
from typing import Protocol

from domains_store.model import Atom, Domain, KnowledgeBase, Literal, Problem


class PlanStatus(enum.StrEnum):
    SOLVED = "solved"
    UNSOLVABLE = "unsolvable"
    TIMEOUT = "timeout"
    ERROR = "error"


@dataclass(frozen=True)
class PlanningTask:
    """A planning problem over a domain: typed objects, a closed-world initial state, a goal.

    Objects may carry several types; planners compile that away themselves. The domain's
    constants are always among `objects` (they are added, first, when missing), so no entry
    point can forget them. `function_values` give the static functions action costs refer
    to; with `minimize_cost` plans should be cheap in `total-cost`, otherwise short.
    """

    domain: Domain
    objects: tuple[tuple[str, tuple[str, ...]], ...]
    init: frozenset[Atom]
    goal: tuple[Literal, ...]
    function_values: tuple[tuple[Atom, int], ...] = ()
    minimize_cost: bool = False

    def __post_init__(self) -> None:
        if self.domain.constants:
            have = {o for o, _ in self.objects}
            missing = tuple((c, (t,)) for c, t in self.domain.constants if c not in have)
            if missing:
                object.__setattr__(self, "objects", missing + tuple(self.objects))

    @staticmethod
    def from_kb(
        kb: KnowledgeBase, init: frozenset[Atom], goal: tuple[Literal, ...]
    ) -> PlanningTask:
        """The task of reaching `goal` from `init` with the KB's domain and objects."""
        return PlanningTask(kb.domain, tuple(kb.all_objects()), frozenset(init), tuple(goal))

    @staticmethod
    def from_problem(domain: Domain, problem: Problem) -> PlanningTask:
        """The task a PDDL problem states (objects, initial state, goal, costs, metric)."""
        return PlanningTask(
            domain,
            problem.objects,
            problem.init,
            problem.goal,
            problem.function_values,
            problem.minimize_cost,
        )

    @property
    def uses_costs(self) -> bool:
        """True if action costs count (a cost metric over a domain with cost effects)."""
        return self.minimize_cost and self.domain.has_costs

    def goal_holds(self) -> bool:
        """True if the goal already holds in the initial state."""
        return all(lit.holds_in(self.init) for lit in self.goal)


@dataclass(frozen=True)
class PlanResult:
    """The outcome of one planner call.

    `plan` holds ground steps `(action, arg, ...)` when `status` is SOLVED (empty if the goal
    already held); `message` carries the planner's own words on error.
    """

    status: PlanStatus
    plan: tuple[tuple[str, ...], ...] = ()
    time_s: float = 0.0
    message: str = ""
    cached: bool = False
    stats: dict[str, float] = field(default_factory=dict, compare=False, hash=False)

    @property
    def solved(self) -> bool:
        return self.status is PlanStatus.SOLVED

    def to_json(self) -> dict[str, object]:
        return {
            "status": self.status.value,
            "plan": [list(s) for s in self.plan],
            "time_s": round(self.time_s, 6),
            **({"message": self.message} if self.message else {}),
        }


class Planner(Protocol):
    """Anything that turns a PlanningTask into a PlanResult within a timeout."""

    name: str

    def solve(self, task: PlanningTask, timeout_s: float = 10.0) -> PlanResult: ...

    def close(self) -> None: ...
