"""A phase of Algorithm 1: the frozen record of what it samples, how it ends, what it finds.

The explorer runs phases one after the other (`Explorer.run`); generalization and case C2 make
their own phases and run them through the explorer, which they see as a `PhaseHost`.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Literal, Protocol

from domains_store.model import Atom, KnowledgeBase
from workers.explore.completion import Completion, Reached
from workers.explore.config import ExplorerConfig, LengthStrategy
from workers.explore.context import ExplorationContext, SequenceRun
from workers.explore.step import Step

#: What a success of a phase extends: new meta-actions for the goal (`c1`), the action that
#: failed in the plan (`c2`), or the learned actions used, for other objects (`generalize`).
Mode = Literal["c1", "c2", "generalize"]


@dataclass(frozen=True)
class KeyAction:
    """A key action with some parameters fixed (by a demonstration, a candidate, a plan)."""

    action: str
    given: tuple[tuple[str, str], ...] = ()
    continuous: tuple[tuple[str, object], ...] = ()


@dataclass(frozen=True)
class Phase:
    """One phase: its name, its budget (seconds, cut to what the run has left when it starts),
    the knowledge its samples are drawn and completed with (relaxed in generalization), the
    relevant objects, and what a success extends (`mode`).

    A sample has between `lengths` key actions (never fewer than `given`), chosen by
    `strategy`; it ends with the `given` key actions. Learned positions in `reuse_positions`
    (by parameter) are drawn instead of fresh ones with `config.reuse_learned_position`;
    `obstacle_bias` is the chance that a binding with something in the way is preferred;
    with `learned_keys`, learned actions may be drawn as key actions. A phase that may yield
    gives way to the next when it finds nothing to execute or (generalization, C2) nothing
    that reaches the goal."""

    name: str
    budget_s: float
    kb: KnowledgeBase
    relevant: tuple[str, ...]
    mode: Mode
    given: tuple[KeyAction, ...] = ()
    lengths: tuple[int, int] = (1, 1)
    strategy: LengthStrategy = LengthStrategy.FULL
    reuse_positions: Mapping[str, Sequence[str]] | None = None
    obstacle_bias: float = 0.0
    learned_keys: bool = False
    may_yield: bool = True


@dataclass
class ExplorationResult:
    """What an exploration found."""

    success: bool
    kb: KnowledgeBase
    phase: str = ""
    sequence: tuple[Step, ...] = ()
    new_actions: tuple[str, ...] = ()
    changed_actions: tuple[str, ...] = ()
    iterations: int = 0
    time_s: float = 0.0
    phases: list[dict[str, object]] = field(default_factory=list)
    #: other ways to keep what was found (case C2: new meta-actions for the whole sequence,
    #: where adapting the failed plan's actions is not enough)
    alternatives: tuple[KnowledgeBase, ...] = ()

    @property
    def reached(self) -> bool:
        """True if some sample reached the goal in simulation (kept or not)."""
        return self.success or any(p.get("goal_reached") for p in self.phases)


@dataclass(frozen=True)
class GoalReached:
    """A sequence that reached the goal in `phase`: the knowledge it was run with (with the
    positions it uses), its completion and its run (which says where the goal held)."""

    phase: Phase
    kb: KnowledgeBase
    completion: Completion
    run: SequenceRun


@dataclass(frozen=True)
class PhaseEnd:
    """How a phase ended: what it found (None: nothing kept) and, if every sample came to fail
    at one step that failed before (the phase was stuck), that step."""

    result: ExplorationResult | None
    stuck_at: Step | None = None


class PhaseHost(Protocol):
    """The explorer as the phases it runs for generalization and case C2 see it."""

    @property
    def ctx(self) -> ExplorationContext: ...

    @property
    def config(self) -> ExplorerConfig: ...

    @property
    def init(self) -> frozenset[Atom]:
        """The initial state as the robot observed it when the exploration started."""
        ...

    @property
    def entities(self) -> tuple[str, ...]:
        """The goal's objects."""
        ...

    def relevant(self, kb: KnowledgeBase, radius: float) -> tuple[str, ...]:
        """The goal entities and the objects of `kb` within `radius` of them initially."""
        ...

    def run_phase(self, phase: Phase) -> PhaseEnd:
        """Run `phase`'s sampling loop to its end."""
        ...

    def succeed(self, hit: GoalReached, reached: list[Reached]) -> ExplorationResult | None:
        """Refine, discover and extend from `hit`, a sequence that reached the goal (key
        boundaries refinement reaches go to `reached`); the result if it is accepted."""
        ...

    def count_iteration(self) -> None:
        """Count one more iteration of the exploration."""
        ...

    def log_phase(self, summary: dict[str, object]) -> None:
        """Add `summary` to the exploration's phase log."""
        ...
