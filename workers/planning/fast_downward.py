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
from pathlib import Path

from workers.planning.base import PlanningTask, PlanResult, PlanStatus
from workers.planning.compile import planner_pddl
from workers.planning.grounding import ground, split_static
from workers.planning.sas import sas_template, sas_text

log = logging.getLogger(__name__)

# Eager rather than lazy greedy search: on the tasks sequence completion poses, lazy search
# wanders over navigation plateaus (1,054 steps over 208 recorded (c1)/(c4) tasks, eager 722,
# which A* with LM-cut confirms optimal) for about 2.5 ms more per call, and every step saved
# is a skill the simulation does not have to run.
SEARCH = "eager_greedy([ff()], preferred=[ff()])"
# Exit codes of Fast Downward's search (driver/returncodes.py): proved unsolvable, or the
# complete search space was exhausted without a plan.
_UNSOLVABLE_CODES = {10, 11, 12}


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
    """Grounds the task in-process (memoised per domain, objects and static facts), writes a
    SAS+ task and pipes it into Fast Downward's search binary. One process start per call,
    about a millisecond, and no Python start-up on the path."""

    name = "fast-downward"

    def __init__(self, search: str = SEARCH) -> None:
        self.search = search
        self.binary = str(search_binary())
        self._tmp = tempfile.TemporaryDirectory(prefix="metaskill-fd-")
        self._calls = 0

    def close(self) -> None:
        self._tmp.cleanup()

    def solve(self, task: PlanningTask, timeout_s: float = 10.0) -> PlanResult:
        t0 = time.perf_counter()
        if task.goal_holds():
            return PlanResult(PlanStatus.SOLVED, (), time.perf_counter() - t0)
        static, _ = split_static(task.domain, task.init)
        gt = ground(task.domain, task.objects, static)
        index = gt.index
        goal: list[tuple[int, int]] = []
        for lit in task.goal:
            i = index.get(lit.atom)
            if i is None or lit.atom.predicate not in gt.fluent_predicates:
                # Nothing can change this atom: the goal literal is decided now.
                if not lit.holds_in(task.init):
                    return PlanResult(
                        PlanStatus.UNSOLVABLE,
                        (),
                        time.perf_counter() - t0,
                        f"goal {lit} is false and no action changes it",
                    )
                continue
            if lit.positive and i not in gt.achievable and not lit.holds_in(task.init):
                return PlanResult(
                    PlanStatus.UNSOLVABLE, (), time.perf_counter() - t0, f"no action achieves {lit}"
                )
            if not lit.positive and i not in gt.deletable and not lit.holds_in(task.init):
                return PlanResult(
                    PlanStatus.UNSOLVABLE, (), time.perf_counter() - t0, f"no action achieves {lit}"
                )
            goal.append((i, 0 if lit.positive else 1))
        if not goal:
            return PlanResult(PlanStatus.SOLVED, (), time.perf_counter() - t0)
        init_true = [a in task.init for a in gt.atoms]
        text = sas_text(sas_template(gt), init_true, goal)
        self._calls += 1
        plan_file = Path(self._tmp.name) / f"plan-{os.getpid()}-{self._calls}"
        cmd = [self.binary, "--search", self.search, "--internal-plan-file", str(plan_file)]
        t_search = time.perf_counter()
        code, out = _run(cmd, text, timeout_s, self._tmp.name)
        elapsed = time.perf_counter() - t0
        stats = {"search_s": time.perf_counter() - t_search, "operators": float(len(gt.operators))}
        if code is None:
            return PlanResult(
                PlanStatus.TIMEOUT, (), elapsed, f"no plan within {timeout_s} s", stats=stats
            )
        if code == 0 and plan_file.exists():
            plan = _read_plan(plan_file)
            plan_file.unlink()
            return PlanResult(PlanStatus.SOLVED, plan, elapsed, stats=stats)
        if code in _UNSOLVABLE_CODES:
            return PlanResult(
                PlanStatus.UNSOLVABLE, (), elapsed, "search space exhausted", stats=stats
            )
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
            return PlanResult(
                PlanStatus.ERROR, (), elapsed, f"Fast Downward exited with {code}:\n{_tail(out)}"
            )
        finally:
            for f in work.iterdir():
                f.unlink()
            work.rmdir()
