"""One goal's run as a method's runner receives it: what is fixed for the run
(`GoalRunSetup`, frozen, built by keyword) and the log of what the runner found
(`GoalRunLog`, written only by the runner, through its methods)."""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, replace

from domains_store.model import GoalRecord, KnowledgeBase, Literal
from workers.explore.config import ExplorerConfig, preset
from workers.explore.context import EventSink
from workers.explore.goal import GoalRequest
from workers.explore.observation import observe_state
from workers.explore.scene_info import scene_vocabulary
from workers.explore.verification import PlanRun, Verifier, goal_entities
from workers.planning.base import Planner, PlanningTask
from workers.world import GeometricWorld, World

#: what the phase log keeps of each exploration phase's summary
PHASE_KEYS = ("phase", "time_s", "iterations", "success", "executed", "goal_reached", "yielded")


def emit_since(on_event: EventSink | None, t0: float, kind: str, **data: object) -> None:
    """Send event `kind` with `data` and the seconds since `t0` (`time.perf_counter`) to
    `on_event`, if there is one."""
    if on_event is not None:
        on_event({"type": kind, "t": round(time.perf_counter() - t0, 3), **data})


@dataclass(frozen=True, kw_only=True)
class GoalRunSetup:
    """What one goal's run works with, fixed when planning has failed. `knowledge` is what is
    kept (for every object it knows); `kb` is the same knowledge acting on the world's
    objects. `initial` is the world's saved initial state (the world is restored to it before
    each use). `first` is the attempt by planning that failed. `protected` are the goals the
    knowledge recorded (and those the caller added) that every kept extension must still
    reach, this goal excluded. `t0` (`time.perf_counter`) is when the goal's run began: events
    carry the seconds since."""

    knowledge: KnowledgeBase
    kb: KnowledgeBase
    world: World
    initial: int
    request: GoalRequest
    planner: Planner
    verifier: Verifier
    volatile: tuple[str, ...]
    protected: tuple[GoalRecord, ...]
    first: PlanRun
    t0: float
    on_event: EventSink | None = None
    should_stop: Callable[[], bool] | None = None

    @property
    def case(self) -> str:
        """ "C1" if planning found no plan, "C2" if the plan failed when executed."""
        return "C1" if self.first.outcome == "no_plan" else "C2"

    @property
    def record(self) -> GoalRecord:
        """This goal as the knowledge records it once solved."""
        return GoalRecord(self.request.goal, self.request.variant)

    def emit(self, kind: str, **data: object) -> None:
        """Send event `kind` with `data` and the seconds since the goal's run began."""
        emit_since(self.on_event, self.t0, kind, **data)

    def config(self) -> ExplorerConfig:
        """The request's configuration, or its method's preset in the vocabulary of the
        scene."""
        if self.request.config is not None:
            return self.request.config
        cfg = preset(
            self.request.method,
            l_max=self.request.l_max,
            budget_s=self.request.budget_s,
            physics_free=not isinstance(self.world, GeometricWorld),
            vocabulary=scene_vocabulary(self.kb),
        )
        return replace(cfg, clock=self.request.clock)

    def plans(self, kb: KnowledgeBase, goal: tuple[Literal, ...]) -> bool:
        """True if the planner finds a plan for `goal` with `kb` from the observed initial
        state. After: the world is in its initial state."""
        world = self.world
        world.restore(self.initial)
        entities = goal_entities(goal)
        known = set(kb.object_types) | {c for c, _ in kb.domain.constants}
        objects = sorted((set(entities) | set(world.objects_near(list(entities), 1.0))) & known)
        init = observe_state(world, kb, objects, self.volatile)
        return self.planner.solve(PlanningTask.from_kb(kb, init, goal), 30.0).solved


class GoalRunLog:
    """What one goal's run found, written by its runner only: the counters (`metrics`), a
    summary per exploration phase (`phases`), the checks of the last verified decision
    (`checks`), why the first candidates were not kept (`rejections`) and the protected goals
    verification found already lost (`dropped`). Readers get copies."""

    #: how many reasons for rejected candidates are kept
    MAX_REJECTIONS = 5

    def __init__(self, case: str) -> None:
        """An empty log of a run of `case` ("C1" or "C2"), which the metrics begin with."""
        self._metrics: dict[str, float | int] = {"case": 1 if case == "C1" else 2}
        self._phases: list[dict[str, object]] = []
        self._checks: list[dict[str, object]] = []
        self._rejections: list[str] = []
        self._dropped: list[tuple[str, str]] = []

    # --- reading ---------------------------------------------------------------------------
    @property
    def metrics(self) -> dict[str, float | int]:
        """The counters so far, in the order first written."""
        return dict(self._metrics)

    @property
    def phases(self) -> list[dict[str, object]]:
        """The summaries of the exploration phases run so far, in order."""
        return [dict(p) for p in self._phases]

    @property
    def checks(self) -> list[dict[str, object]]:
        """The checks (as JSON) of the last decision that kept a candidate; empty before."""
        return list(self._checks)

    @property
    def rejections(self) -> tuple[str, ...]:
        """Why the first candidates found were not kept (at most `MAX_REJECTIONS`)."""
        return tuple(self._rejections)

    def protected(self, records: Iterable[GoalRecord]) -> list[GoalRecord]:
        """`records` (in their order) without those dropped from protection."""
        return [r for r in records if r.key not in self._dropped]

    # --- writing (the runner only) ---------------------------------------------------------
    def set_metrics(self, values: Mapping[str, float | int]) -> None:
        """Set each counter of `values` (replacing what it was). After: `metrics` has them."""
        self._metrics.update(values)

    def add_counts(self, counts: Mapping[str, float | int]) -> None:
        """Add each of `counts` to its counter (0 if new), rounded to 4 decimal places."""
        for k, v in counts.items():
            self._metrics[k] = round(self._metrics.get(k, 0) + v, 4)

    def add_phases(self, summaries: Sequence[Mapping[str, object]]) -> None:
        """Append the exploration phases' `summaries`, each cut to the keys of `PHASE_KEYS`."""
        self._phases.extend({k: p[k] for k in PHASE_KEYS if k in p} for p in summaries)

    def record_rejection(self, why: str | None) -> None:
        """Count one candidate that did not verify (`candidates_rejected`) and keep `why`
        (the first failed check, if any) while fewer than `MAX_REJECTIONS` are kept."""
        self._metrics["candidates_rejected"] = int(self._metrics.get("candidates_rejected", 0)) + 1
        if why is not None and len(self._rejections) < self.MAX_REJECTIONS:
            self._rejections.append(why)

    def record_checks(self, checks: Sequence[dict[str, object]]) -> None:
        """Keep `checks` as those of the last decision that kept a candidate (replacing the
        ones before)."""
        self._checks[:] = checks

    def drop_record(self, record: GoalRecord) -> None:
        """Protect `record` no longer (it fails with the old knowledge too)."""
        if record.key not in self._dropped:
            self._dropped.append(record.key)
