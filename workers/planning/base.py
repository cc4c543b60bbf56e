"""What a planner is given and what it returns."""

from __future__ import annotations

import enum
from dataclasses import dataclass, field
from typing import Protocol

from domains_store.model import Atom, Domain, KnowledgeBase, Literal


class PlanStatus(enum.StrEnum):
    SOLVED = "solved"
    UNSOLVABLE = "unsolvable"
    TIMEOUT = "timeout"
    ERROR = "error"


@dataclass(frozen=True)
class PlanningTask:
    """A planning problem over a domain: typed objects, a closed-world initial state, a goal.

    Objects may carry several types; planners compile that away themselves.
    """

    domain: Domain
    objects: tuple[tuple[str, tuple[str, ...]], ...]
    init: frozenset[Atom]
    goal: tuple[Literal, ...]

    @staticmethod
    def from_kb(
        kb: KnowledgeBase, init: frozenset[Atom], goal: tuple[Literal, ...]
    ) -> PlanningTask:
        """The task of reaching `goal` from `init` with the KB's domain and objects."""
        return PlanningTask(kb.domain, tuple(kb.all_objects()), frozenset(init), tuple(goal))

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
