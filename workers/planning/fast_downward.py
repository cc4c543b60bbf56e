"""Fast Downward adapters: our grounding piped into the search binary, and the plain driver.

Fast Downward is GPL-3 and ships in the `up-fast-downward` wheel; we only ever run its
executables as separate processes and never import its Python modules.
"""

from __future__ import annotations

import contextlib
import importlib.util
import logging
import os
import signal
import subprocess
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

from workers import work
from workers.planning.base import PlanningTask, PlanResult, PlanStatus
from workers.planning.compile import planner_pddl
from workers.planning.grounding import GroundingTimeout, GroundTask, ground, split_static
from workers.planning.sas import sas_template, sas_text
from workers.planning.search import DEFAULT_BUDGET, Outcome, SearchResult, short_plan

log = logging.getLogger(__name__)

# Eager rather than lazy greedy search for small tasks: on the tasks sequence completion poses,
# lazy search wanders over navigation plateaus (1,054 steps over 208 recorded (c1)/(c4) tasks,
# eager 722, which A* with LM-cut confirms optimal) for about 2.5 ms more per call, and every
# step saved is a skill the simulation does not have to run. One FF heuristic serves both as
# evaluator and for preferred operators (`let`), so each state is evaluated once.
EAGER_FF = "let(hff, ff(), eager_greedy([hff], preferred=[hff]))"
# The first iteration of LAMA, as the driver's `lama-first` alias runs it: for large tasks.
LAMA_FIRST = (
    "let(hlm, eval_modify_costs(landmark_sum(lm_factory=lm_reasonable_orders_hps(lm_rhw()),"
    "pref=false),cost_type=one),let(hff, eval_modify_costs(ff(),cost_type=one),"
    "lazy_greedy([hff,hlm],preferred=[hff,hlm],cost_type=one,reopen_closed=false)))"
)
# Cost-aware: LAMA's second iteration (heuristics and search see cost + 1 per operator, so
# cheap plans are preferred and zero-cost operators cannot trap the search).
LAMA_COSTS = (
    "let(hlm, eval_modify_costs(landmark_sum(lm_factory=lm_reasonable_orders_hps(lm_rhw()),"
    "pref=false),cost_type=plusone),let(hff, eval_modify_costs(ff(),cost_type=plusone),"
    "lazy_greedy([hff,hlm],preferred=[hff,hlm],reopen_closed=false)))"
)
# Optimal: A* with LM-cut (the driver's seq-opt-lmcut); plans of the least cost or length.
ASTAR_LMCUT = "astar(lmcut())"
# Another order: lazy A* on FF (w = 1, not admissible) with successors shuffled by a fixed
# seed (preferred ones first), so ties fall elsewhere than in the other configurations; seeded,
# so reproducible. (Greedy search with shuffled successors wanders: a first step to anywhere
# keeps its h, and the plans it finds walk there for nothing.)
SHUFFLED = (
    "let(hff, ff(), lazy_wastar([hff], preferred=[hff], w=1, randomize_successors=true, "
    "preferred_successors_first=true, random_seed=7))"
)
#: Search configurations by name (the portfolio and the single-configuration planners).
SEARCH_CONFIGS = {
    "eager-ff": EAGER_FF,
    "lama-first": LAMA_FIRST,
    "lama-costs": LAMA_COSTS,
    "astar-lmcut": ASTAR_LMCUT,
    "shuffled": SHUFFLED,
}
SEARCH = EAGER_FF
# Tasks with more operators than this are large: LAMA first, eager FF as the fallback. The
# robot's own tasks grow past 2,000 operators as it learns (2,489 after the scenario table's
# nine goals), and lazy LAMA wanders there: 18 steps, walking to the can first and back, where
# eager FF and A* find the 12 that a plan needs; the extra walks are skills the robot runs.
LARGE_TASK_OPERATORS = 10_000
# The share of the remaining time the first configuration of the portfolio gets.
FIRST_SHARE = 0.5
# Exit codes of Fast Downward (driver/returncodes.py): proved unsolvable by the translator or
# by a complete search. 12 is an incomplete search that ended without a plan: no proof, so it
# is never reported as unsolvable (the portfolio tries its next configuration).
_UNSOLVABLE_CODES = {10, 11}
_INCOMPLETE_CODE = 12
_GAVE_UP = "the search gave up without a plan (it is incomplete): no proof of unsolvability"


class PlannerNotInstalled(RuntimeError):
    """The Fast Downward executables were not found."""


def fast_downward_root() -> Path:
    """The `downward` folder of the installed up-fast-downward wheel (found without importing
    the package, whose modules we keep at arm's length)."""
    env = os.environ.get("METASKILL_FAST_DOWNWARD")
    if env:
        return Path(env)
    spec = importlib.util.find_spec("up_fast_downward")
    if spec is None or not spec.submodule_search_locations:
        raise PlannerNotInstalled("the up-fast-downward wheel is not installed")
    root = Path(next(iter(spec.submodule_search_locations))) / "downward"
    if not (root / "fast-downward.py").exists():
        raise PlannerNotInstalled(f"no Fast Downward in {root}")
    return root


def search_binary() -> Path:
    """Path of the `downward` search executable."""
    path = fast_downward_root() / "builds" / "release" / "bin" / "downward"
    if not path.exists():
        raise PlannerNotInstalled(f"no search binary at {path}")
    return path


def _run(
    cmd: list[str], stdin_text: str | None, timeout_s: float, cwd: str
) -> tuple[int | None, str]:
    """Run `cmd` in its own process group; on timeout kill the whole group.

    Returns (exit code or None on timeout, combined output)."""
    proc = subprocess.Popen(
        cmd,
        stdin=subprocess.PIPE if stdin_text is not None else subprocess.DEVNULL,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        cwd=cwd,
        text=True,
        start_new_session=True,
    )
    try:
        out, _ = proc.communicate(stdin_text, timeout=timeout_s)
        return proc.returncode, out
    except subprocess.TimeoutExpired:
        _kill_group(proc)
        return None, ""
    except BaseException:
        _kill_group(proc)
        raise


def _kill_group(proc: subprocess.Popen[str]) -> None:
    with contextlib.suppress(ProcessLookupError):
        os.killpg(proc.pid, signal.SIGKILL)
    proc.communicate()


def _read_plan(path: Path) -> tuple[tuple[str, ...], ...]:
    steps = []
    for line in path.read_text().splitlines():
        line = line.strip()
        if not line or line.startswith(";"):
            continue
        steps.append(tuple(line.strip("()").split()))
    return tuple(steps)


def _tail(text: str, lines: int = 15) -> str:
    return "\n".join(text.strip().splitlines()[-lines:])


class FastDownwardPlanner:
    """Grounds the task in-process (memoised), then runs a small portfolio: an optimal
    in-process search on a budget for short plans, then Fast Downward's search binary on a
    SAS+ task piped in, with the configuration chosen by task size and cost metric and a
    second one if the first gives up within its share of the time.

    `configs` fixes the Fast Downward configurations (names in SEARCH_CONFIGS) instead of
    choosing them; `short_budget` is the in-process search's budget (0: skip it). The time
    limit covers grounding and search; running out gives TIMEOUT, never UNSOLVABLE."""

    name = "fast-downward"

    def __init__(
        self,
        search: str | None = None,
        configs: tuple[str, ...] | None = None,
        short_budget: int = DEFAULT_BUDGET,
    ) -> None:
        if search is not None:  # a raw search string (kept for callers that pass one)
            configs = (search,)
        for c in configs or ():
            if c not in SEARCH_CONFIGS and "(" not in c:
                raise KeyError(f"unknown search configuration {c!r}; known: {list(SEARCH_CONFIGS)}")
        self.configs = configs
        self.short_budget = short_budget
        self.binary = str(search_binary())
        self._tmp = tempfile.TemporaryDirectory(prefix="metaskill-fd-")
        self._calls = 0

    def close(self) -> None:
        self._tmp.cleanup()

    def _portfolio(self, task: PlanningTask, gt: GroundTask) -> tuple[str, ...]:
        if self.configs is not None:
            return self.configs
        if task.uses_costs:
            return ("lama-costs", "lama-first")
        if len(gt.operators) > LARGE_TASK_OPERATORS:
            return ("lama-first", "eager-ff")
        return ("eager-ff", "lama-first")

    def solve(self, task: PlanningTask, timeout_s: float = 10.0) -> PlanResult:
        t0 = time.perf_counter()
        deadline = t0 + timeout_s
        if task.goal_holds():
            return PlanResult(PlanStatus.SOLVED, (), time.perf_counter() - t0)
        static, fluent = split_static(task.domain, task.init)
        try:
            gt = ground(
                task.domain, task.objects, static, fluent, task.function_values, deadline=deadline
            )
        except GroundingTimeout:
            return PlanResult(
                PlanStatus.TIMEOUT,
                (),
                time.perf_counter() - t0,
                f"grounding took over {timeout_s} s",
            )
        t_ground = time.perf_counter()
        stats = {"ground_s": t_ground - t0, "operators": float(len(gt.operators))}
        work.charge("plan")
        work.charge("plan_operator", len(gt.operators))
        if task.uses_costs and gt.missing_cost:
            return PlanResult(
                PlanStatus.ERROR, (), t_ground - t0, f"action cost {gt.missing_cost}", stats=stats
            )
        goal, decided = self._goal(task, gt)
        if decided is not None:
            return PlanResult(decided[0], (), time.perf_counter() - t0, decided[1], stats=stats)
        if not goal:
            return PlanResult(PlanStatus.SOLVED, (), time.perf_counter() - t0, stats=stats)
        index = gt.index
        init_true = [a in task.init for a in gt.atoms]
        if self.short_budget > 0 and self.configs is None:
            short = self._short(gt, init_true, goal, task.uses_costs)
            stats["short_expanded"] = float(short.expanded)
            work.charge("plan_node", short.expanded)
            if short.outcome is not Outcome.BUDGET:
                elapsed = time.perf_counter() - t0
                if short.outcome is Outcome.SOLVED:
                    plan = tuple((gt.operators[i].name, *gt.operators[i].args) for i in short.plan)
                    return PlanResult(PlanStatus.SOLVED, plan, elapsed, stats=stats)
                return PlanResult(
                    PlanStatus.UNSOLVABLE, (), elapsed, "search space exhausted", stats=stats
                )
        del index
        text = sas_text(sas_template(gt, task.uses_costs), init_true, goal)
        configs = self._portfolio(task, gt)
        result: PlanResult | None = None
        for k, config in enumerate(configs):
            remaining = deadline - time.perf_counter()
            if remaining <= 0:
                break
            share = remaining if k == len(configs) - 1 else remaining * FIRST_SHARE
            result = self._search(config, text, share, stats)
            if result.status is not PlanStatus.TIMEOUT and result.message != _GAVE_UP:
                break
        elapsed = time.perf_counter() - t0
        if result is None or result.status is PlanStatus.TIMEOUT:
            return PlanResult(
                PlanStatus.TIMEOUT, (), elapsed, f"no plan within {timeout_s} s", stats=stats
            )
        return replace(result, time_s=elapsed)

    def _goal(
        self, task: PlanningTask, gt: GroundTask
    ) -> tuple[list[tuple[int, int]], tuple[PlanStatus, str] | None]:
        """The goal as (variable, value) pairs, or a decided outcome (the goal cannot change)."""
        index = gt.index
        goal: list[tuple[int, int]] = []
        for lit in task.goal:
            holds = lit.holds_in(task.init)
            i = index.get(lit.atom)
            if i is None or lit.atom.predicate not in gt.fluent_predicates:
                if holds:
                    continue
                if lit.positive and lit.atom.predicate in gt.fluent_predicates:
                    why = f"goal {lit} is not reachable even when deletes are ignored"
                else:
                    why = f"goal {lit} is false and no action changes it"
                return [], (PlanStatus.UNSOLVABLE, why)
            if not holds and lit.positive and i not in gt.achievable:
                return [], (PlanStatus.UNSOLVABLE, f"no action achieves {lit}")
            if not holds and not lit.positive and i not in gt.deletable:
                return [], (PlanStatus.UNSOLVABLE, f"no action achieves {lit}")
            goal.append((i, 0 if lit.positive else 1))
        return goal, None

    def _short(
        self, gt: GroundTask, init_true: list[bool], goal: list[tuple[int, int]], use_costs: bool
    ) -> SearchResult:
        init = sum(1 << i for i, t in enumerate(init_true) if t)
        goal_pos = sum(1 << v for v, val in goal if val == 0)
        goal_neg = sum(1 << v for v, val in goal if val == 1)
        return short_plan(gt, init, goal_pos, goal_neg, use_costs, self.short_budget)

    def _search(
        self, config: str, text: str, timeout_s: float, stats: dict[str, float]
    ) -> PlanResult:
        """One run of the search binary on SAS text `text`."""
        self._calls += 1
        plan_file = Path(self._tmp.name) / f"plan-{os.getpid()}-{self._calls}"
        search = SEARCH_CONFIGS.get(config, config)
        cmd = [self.binary, "--search", search, "--internal-plan-file", str(plan_file)]
        t_search = time.perf_counter()
        work.charge("planner_process")
        code, out = _run(cmd, text, timeout_s, self._tmp.name)
        stats["search_s"] = stats.get("search_s", 0.0) + time.perf_counter() - t_search
        elapsed = time.perf_counter() - t_search
        if code is None:
            return PlanResult(PlanStatus.TIMEOUT, (), elapsed, stats=stats)
        if code == 0 and plan_file.exists():
            plan = _read_plan(plan_file)
            plan_file.unlink()
            return PlanResult(PlanStatus.SOLVED, plan, elapsed, stats=stats)
        if code in _UNSOLVABLE_CODES:
            return PlanResult(
                PlanStatus.UNSOLVABLE, (), elapsed, "search space exhausted", stats=stats
            )
        if code == _INCOMPLETE_CODE:
            return PlanResult(PlanStatus.ERROR, (), elapsed, _GAVE_UP, stats=stats)
        return PlanResult(
            PlanStatus.ERROR,
            (),
            elapsed,
            f"Fast Downward exited with {code}:\n{_tail(out)}",
            stats=stats,
        )


class FastDownwardDriverPlanner:
    """The plain `fast-downward.py --alias lama-first` driver on PDDL files: Fast Downward's own
    translator, two Python start-ups per call. The reference point for the benchmark and a
    cross-check of our grounding."""

    name = "fd-driver"

    def __init__(self, alias: str = "lama-first") -> None:
        self.alias = alias
        self.driver = str(fast_downward_root() / "fast-downward.py")
        self._tmp = tempfile.TemporaryDirectory(prefix="metaskill-fdd-")
        self._calls = 0

    def close(self) -> None:
        self._tmp.cleanup()

    def solve(self, task: PlanningTask, timeout_s: float = 10.0) -> PlanResult:
        t0 = time.perf_counter()
        if task.goal_holds():
            return PlanResult(PlanStatus.SOLVED, (), time.perf_counter() - t0)
        self._calls += 1
        work = Path(self._tmp.name) / f"call-{self._calls}"
        work.mkdir()
        domain_text, problem_text = planner_pddl(task)
        (work / "domain.pddl").write_text(domain_text)
        (work / "problem.pddl").write_text(problem_text)
        cmd = [
            sys.executable,
            self.driver,
            "--alias",
            self.alias,
            "--plan-file",
            "plan",
            "domain.pddl",
            "problem.pddl",
        ]
        code, out = _run(cmd, None, timeout_s, str(work))
        elapsed = time.perf_counter() - t0
        try:
            if code is None:
                return PlanResult(PlanStatus.TIMEOUT, (), elapsed, f"no plan within {timeout_s} s")
            plan_path = work / "plan"
            if code == 0 and plan_path.exists():
                return PlanResult(PlanStatus.SOLVED, _read_plan(plan_path), elapsed)
            if code in _UNSOLVABLE_CODES:
                return PlanResult(PlanStatus.UNSOLVABLE, (), elapsed, "proved unsolvable")
            if code == _INCOMPLETE_CODE:
                return PlanResult(PlanStatus.ERROR, (), elapsed, _GAVE_UP)
            return PlanResult(
                PlanStatus.ERROR, (), elapsed, f"Fast Downward exited with {code}:\n{_tail(out)}"
            )
        finally:
            for f in work.iterdir():
                f.unlink()
            work.rmdir()
