"""A goal as a method's runner receives it (`GoalRequest`, with an optional `Demonstration`) and
what became of it (`GoalOutcome`); the statuses are listed in `workers.explore.api`."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from domains_store.defaults import DEFAULT_BUDGET_S, DEFAULT_CLOCK, DEFAULT_L_MAX
from domains_store.methods import DEFAULT_METHOD
from domains_store.model import KnowledgeBase, Literal
from domains_store.outcomes import JobOutcome
from domains_store.validation import check_demonstration
from workers.explore.config import ExplorerConfig
from workers.explore.phase import KeyAction


@dataclass(frozen=True)
class Demonstration:
    """Key skills with some of their parameters, e.g. `place obj=lid1; place obj=cube1`.

    Parameter names are the skill's PDDL parameter names without the `?`."""

    skills: tuple[str, ...]
    parameters: tuple[dict[str, str], ...] = ()

    def key_actions(self) -> tuple[KeyAction, ...]:
        params = self.parameters or tuple({} for _ in self.skills)
        if len(params) != len(self.skills):
            raise ValueError("a demonstration needs one parameter set per skill")
        return tuple(
            KeyAction(skill, tuple(sorted((f"?{k.lstrip('?')}", v) for k, v in p.items())))
            for skill, p in zip(self.skills, params, strict=True)
        )

    @staticmethod
    def parse(text: str) -> Demonstration:
        """`"place obj=lid1; place obj=cube1"` -> a demonstration (ValueError if malformed)."""
        skills: list[str] = []
        params: list[dict[str, str]] = []
        for part in text.split(";"):
            words = part.split()
            if not words:
                continue
            skills.append(words[0].lower())
            p: dict[str, str] = {}
            for w in words[1:]:
                if "=" not in w:
                    raise ValueError(f"expected name=value in the demonstration, got {w!r}")
                k, v = w.split("=", 1)
                p[k.lower().lstrip("?")] = v.lower()
            params.append(p)
        if not skills:
            raise ValueError("empty demonstration")
        return Demonstration(tuple(skills), tuple(params))

    def check(self, kb: KnowledgeBase) -> None:
        """Raise ValueError (`Invalid`) naming an unknown skill, parameter or object: the
        API's check (`domains_store.validation.check_demonstration`)."""
        check_demonstration(kb, self.skills, self.parameters)


@dataclass(frozen=True)
class GoalRequest:
    """A goal and how to explore for it. `variant` names the scene's initial-state variant the
    world is in ("" for the base scene): it is recorded with the goal once it is solved."""

    goal: tuple[Literal, ...]
    method: str = DEFAULT_METHOD
    budget_s: float = DEFAULT_BUDGET_S
    seed: int = 0
    demonstration: Demonstration | None = None
    l_max: int = DEFAULT_L_MAX
    config: ExplorerConfig | None = None
    variant: str = ""
    #: what `budget_s` counts (`context.CLOCKS`: "wall", "cpu" or "work"); with `config`, its own
    clock: str = DEFAULT_CLOCK


#: The outcomes that count as success.
SUCCESS = (JobOutcome.SOLVED_BY_PLANNING, JobOutcome.LEARNED, JobOutcome.REACHED_BY_SEARCH)


@dataclass
class GoalOutcome:
    """What happened to a goal (see the module docstring for `status`)."""

    status: JobOutcome
    kb: KnowledgeBase
    plan: list[tuple[str, ...]] = field(default_factory=list)
    new_actions: list[str] = field(default_factory=list)
    changed_actions: list[str] = field(default_factory=list)
    metrics: dict[str, float | int] = field(default_factory=dict)
    message: str = ""
    sequence: list[str] = field(default_factory=list)
    #: exploration reached the goal in simulation (whether or not that could be kept)
    reached: bool = False
    #: the checks of the kept knowledge: this goal and every goal recorded before
    checks: list[dict[str, object]] = field(default_factory=list)
    #: per exploration phase: its time, iterations, runs executed, goal reached, yielded
    phases: list[dict[str, object]] = field(default_factory=list)
    #: the attempt by planning with the knowledge as it was (a `verification.PlanRun`)
    first: Any = None

    @property
    def success(self) -> bool:
        return self.status in SUCCESS

    @property
    def solved_by_planning_after(self) -> bool:
        """True if the kept knowledge reaches the goal by planning alone."""
        return self.status in (JobOutcome.SOLVED_BY_PLANNING, JobOutcome.LEARNED)

    def to_json(self) -> dict[str, object]:
        return {
            "status": self.status,
            "success": self.success,
            "reached": self.reached or self.status in SUCCESS,
            "learned": self.status == JobOutcome.LEARNED,
            "plan": [list(s) for s in self.plan],
            "new_actions": self.new_actions,
            "changed_actions": self.changed_actions,
            "solved_by_planning_after": self.solved_by_planning_after,
            "checks": self.checks,
            "phases": self.phases,
            "metrics": self.metrics,
            "message": self.message,
            "sequence": self.sequence,
        }
