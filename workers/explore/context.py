"""What one exploration run uses: its resources, its configuration, its sampled positions."""

from __future__ import annotations

import logging
import os
import random
import time
from collections import Counter, OrderedDict, defaultdict
from collections.abc import Callable, Collection, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import InitVar, dataclass, field, replace

from domains_store.model import Atom, KnowledgeBase, Literal
from workers import work
from workers.execution import execute_step, goal_holds
from workers.explore.config import ExplorerConfig
from workers.explore.positions import PositionPool
from workers.explore.sampling import Sampler
from workers.explore.step import Step
from workers.planning.base import Planner, PlanningTask, PlanResult
from workers.world import World

log = logging.getLogger(__name__)

#: Where a run's events go: each is a dict with its kind as `event` and the time as `t`.
EventSink = Callable[[dict[str, object]], None]


#: the reason of a run that stopped at a prefix that failed before (restored, not re-run)
CACHED_FAILURE = "failed before (cached)"


class Cancelled(Exception):
    """The caller asked the exploration to stop."""


def cpu_seconds() -> float:
    """CPU seconds used so far by this process and by its children that have ended (the
    planner runs as one per call)."""
    t = os.times()
    return t.user + t.system + t.children_user + t.children_system


#: what a budget's seconds count, by name (`ExplorerConfig.clock`): `wall`, the time that
#: passes (what a user waits); `cpu`, the CPU time, which other processes on the machine do not
#: take (but a busy host still slows); or `work`, the work done, counted (`workers.work`), so a
#: seeded run does exactly the same work and ends the same way on any machine
CLOCKS: dict[str, Callable[[], float]] = {
    "wall": time.perf_counter,
    "cpu": cpu_seconds,
    "work": work.work_seconds,
}


def clock_named(name: str) -> Callable[[], float]:
    """The time source called `name`; ValueError naming the known ones otherwise."""
    try:
        return CLOCKS[name]
    except KeyError:
        raise ValueError(f"unknown clock {name!r}; known: {', '.join(CLOCKS)}") from None


@dataclass
class Clock:
    """A budget's clock (`now`: wall-clock by default, see `CLOCKS`) with named sub-timers."""

    now: Callable[[], float] = time.perf_counter
    start: float = field(init=False)
    timers: defaultdict[str, float] = field(default_factory=lambda: defaultdict(float))

    def __post_init__(self) -> None:
        self.start = self.now()

    def elapsed(self) -> float:
        return self.now() - self.start

    @contextmanager
    def timed(self, name: str) -> Iterator[None]:
        t0 = self.now()
        try:
            yield
        finally:
            self.timers[name] += self.now() - t0


class ExecutionCache:
    """World states saved after executed prefixes, so a sequence sharing a prefix with one
    already run restarts from there instead of re-simulating it.

    Keys are (start state id, steps so far); at most `size` states are kept, least recently
    used first out (their world states are freed).
    """

    def __init__(self, world: World, size: int = 512) -> None:
        self.world = world
        self.size = size
        self._states: OrderedDict[tuple[object, ...], tuple[int, bool, bool]] = OrderedDict()
        self.hits = 0
        self.steps_saved = 0

    def get(self, key: tuple[object, ...]) -> tuple[int, bool, bool] | None:
        """(state id, step succeeded, goal held) after the prefix `key`, if saved."""
        hit = self._states.get(key)
        if hit is not None:
            self._states.move_to_end(key)
        return hit

    def put(self, key: tuple[object, ...], state_id: int, ok: bool, goal_held: bool) -> None:
        self._states[key] = (state_id, ok, goal_held)
        while len(self._states) > self.size:
            _, (old, _, _) = self._states.popitem(last=False)
            self.world.free(old)

    def clear(self) -> None:
        for sid, _, _ in self._states.values():
            self.world.free(sid)
        self._states.clear()


@dataclass
class SequenceRun:
    """Result of executing a sequence: how far it got and where the goal first held."""

    executed: int
    failed_at: int | None
    goal_at: int | None
    reason: str = ""

    @property
    def reached(self) -> bool:
        return self.goal_at is not None


class Progress:
    """Where one run reports: events to `on_event`, each with its kind (`event`) and the
    seconds since `clock` started (`t`); an `iteration` event from `tick` when nothing was sent
    for `interval_s`, so long work (sampling that finds nothing, refinement, verification) is
    never silent; and `check_stop`, which raises Cancelled when `should_stop` says so."""

    def __init__(
        self,
        clock: Clock,
        on_event: EventSink | None = None,
        should_stop: Callable[[], bool] | None = None,
        interval_s: float = 2.0,
    ) -> None:
        self.clock = clock
        self.on_event = on_event
        self.should_stop = should_stop
        self.interval_s = interval_s
        #: what runs now, as `tick`'s events name it (the explorer sets it per phase)
        self.phase = ""
        self._last_t = 0.0

    def emit(self, kind: str, **data: object) -> None:
        """Send event `kind` with `data`."""
        self._last_t = self.clock.elapsed()
        if self.on_event is not None:
            self.on_event({"type": kind, "t": round(self.clock.elapsed(), 3), **data})

    def tick(self, **data: object) -> None:
        """An `iteration` event with `phase` and `data`, if nothing was sent for `interval_s`."""
        if self.clock.elapsed() - self._last_t >= self.interval_s:
            self.emit("iteration", phase=self.phase, **data)

    def check_stop(self) -> None:
        """Raise Cancelled if the caller wants the run to stop."""
        if self.should_stop is not None and self.should_stop():
            raise Cancelled()


@dataclass
class ExplorationContext:
    """The resources of one exploration run, the configuration it runs with and the positions
    it samples.

    Resources: the knowledge and the goal explored for, the world (in `initial_state` at the
    start of every sequence run), the planner, the random source, the clock the budget is
    measured on, where progress goes (`progress`: events to `on_event`, stop requests from
    `should_stop`), the counters and the execution cache. The configuration is `config` itself
    (nothing of it is copied here); `positions` the temporary positions drawn, and `sampler`
    what sampling draws with. What a phase of the exploration keeps (the objects it observes,
    the prefixes it reached) is the phase's own and not held here."""

    kb: KnowledgeBase
    world: World
    planner: Planner
    goal: tuple[Literal, ...]
    rng: random.Random
    initial_state: int
    config: ExplorerConfig
    on_event: InitVar[EventSink | None] = None
    should_stop: InitVar[Callable[[], bool] | None] = None
    #: the budget's clock, on `config.clock`
    clock: Clock = field(init=False)
    counters: Counter[str] = field(default_factory=Counter)
    progress: Progress = field(init=False)
    positions: PositionPool = field(init=False)
    exec_cache: ExecutionCache = field(init=False)
    sampler: Sampler = field(init=False)

    def __post_init__(
        self, on_event: EventSink | None, should_stop: Callable[[], bool] | None
    ) -> None:
        self.clock = Clock(clock_named(self.config.clock))
        self.progress = Progress(self.clock, on_event, should_stop, self.config.event_interval_s)
        self.positions = PositionPool(self.config.vocabulary.position_type)
        self.exec_cache = ExecutionCache(self.world)
        self.sampler = Sampler(self.world, self.rng, self.positions, self.config.vocabulary)

    def time_left(self) -> float:
        """Seconds of `config.budget_s` not yet spent."""
        return self.config.budget_s - self.clock.elapsed()

    # --- planning --------------------------------------------------------------------
    def plan(
        self,
        kb: KnowledgeBase,
        init: frozenset[Atom],
        goal: tuple[Literal, ...],
        focus: Collection[str] | None = None,
    ) -> PlanResult:
        """A plan for `goal` from `init` with `kb`. With `focus`, first with only those
        objects (and the domain's constants): a plan over fewer objects is valid over all of
        them and far cheaper to ground and search; if there is none, with every object."""
        self.counters["planner_calls"] += 1
        self.progress.tick(planner_calls=self.counters["planner_calls"])
        with self.clock.timed("planner"):
            task = PlanningTask.from_kb(kb, init, goal)
            if focus is not None:
                constants = {c for c, _ in kb.domain.constants}
                objects = tuple(o for o in task.objects if o[0] in focus or o[0] in constants)
                if len(objects) < len(task.objects):
                    small = replace(task, objects=objects)
                    result = self.planner.solve(small, self.config.planner_timeout_s)
                    if result.solved:
                        return result
                    self.counters["planner_focus_misses"] += 1
            return self.planner.solve(task, self.config.planner_timeout_s)

    # --- execution -------------------------------------------------------------------
    def goal_holds(self) -> bool:
        """True if the goal holds in the world now."""
        return goal_holds(self.world, self.goal)

    def run_sequence(
        self,
        kb: KnowledgeBase,
        steps: Sequence[Step],
        stop_at_goal: bool = True,
        start_state: int | None = None,
    ) -> SequenceRun:
        """Execute `steps` from `start_state` (default: the initial state) with effect
        verification, testing the goal after every step.

        Prefixes already executed are restored from the execution cache instead of being
        simulated again. After: the world is in the state after the last executed step."""
        start = self.initial_state if start_state is None else start_state
        goal_at: int | None = None
        self.world.restore(start)
        if self.goal_holds():
            goal_at = -1
            if stop_at_goal:
                return SequenceRun(0, None, goal_at)
        # Resume after the longest prefix executed before.
        resume_at = 0
        resume_state = start
        for i in range(len(steps)):
            hit = self.exec_cache.get((start, *steps[: i + 1]))
            if hit is None:
                break
            sid, ok, goal_held = hit
            if not ok:
                self.world.restore(sid)
                self.exec_cache.hits += 1
                return SequenceRun(i, i, goal_at, CACHED_FAILURE)
            resume_at, resume_state = i + 1, sid
            if goal_held:
                goal_at = i if goal_at is None else goal_at
                if stop_at_goal:
                    break
            else:
                goal_at = None
        if resume_at:
            self.world.restore(resume_state)
            self.exec_cache.hits += 1
            self.exec_cache.steps_saved += resume_at
            if stop_at_goal and goal_at is not None:
                return SequenceRun(resume_at, None, goal_at)
        for i in range(resume_at, len(steps)):
            self.progress.check_stop()
            self.progress.tick(executed_steps=self.counters["executed_steps"])
            step = steps[i]
            self.counters["executed_steps"] += 1
            with self.clock.timed("execution"):
                rep = execute_step(self.world, kb, step.pddl, dict(step.continuous), index=i)
            held = rep.success and self.goal_holds()
            self.exec_cache.put((start, *steps[: i + 1]), self.world.save(), rep.success, held)
            if not rep.success:
                return SequenceRun(i, i, goal_at, rep.reason)
            if held:
                if goal_at is None:
                    goal_at = i
                if stop_at_goal:
                    return SequenceRun(i + 1, None, goal_at)
            else:
                goal_at = None
        return SequenceRun(len(steps), None, goal_at)
