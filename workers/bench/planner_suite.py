"""Planner suite benchmark: our `metaskill plan` against Fast Downward's driver, task by task.

For every domain/problem pair in a folder, both run as whole processes in the same loop (ours,
then `fast-downward.py --alias lama-first`), each with the same time limit; both plans are
checked by the independent validator (`workers.planning.validate`). The rows give status,
validity, plan length and cost, and the time ratio; the summary counts solved and valid tasks,
wrong "unsolvable" answers, and the ratios' median and maximum.

Both processes run without PYTHONDONTWRITEBYTECODE, so Python byte-code is cached as in a
normal install (the driver's modules are compiled by pip; ours on the first run).
"""

from __future__ import annotations

import json
import logging
import os
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

from domains_store.pddl_parse import PDDLError, parse_domain, parse_problem
from workers.planning.fast_downward import fast_downward_root
from workers.planning.validate import validate_plan

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class SuiteTask:
    """One domain/problem pair, named `folder/problem`."""

    name: str
    domain: Path
    problem: Path


@dataclass(frozen=True)
class RunOutcome:
    """One planner process on one task."""

    status: str  # solved, unsolvable, timeout, error
    time_s: float
    plan: tuple[tuple[str, ...], ...] = ()
    message: str = ""
    valid: bool | None = None  # None: not validated (no plan, or we cannot parse the task)
    length: int = 0
    cost: int = 0


@dataclass(frozen=True)
class TaskRow:
    task: str
    ours: RunOutcome
    driver: RunOutcome

    @property
    def ratio(self) -> float:
        return self.ours.time_s / self.driver.time_s if self.driver.time_s else float("nan")


@dataclass
class SuiteReport:
    rows: list[TaskRow] = field(default_factory=list)

    def summary(self) -> dict[str, float | int]:
        rows = self.rows
        both = [r for r in rows if r.driver.status == "solved"]
        ratios = [r.ratio for r in both if r.ours.status == "solved"]
        over2 = sum(1 for r in both if r.ours.status != "solved" or r.ratio > 2.0)
        pairs = [r for r in both if r.ours.valid and r.driver.valid]
        return {
            "tasks": len(rows),
            "driver_solved": len(both),
            "driver_valid": sum(1 for r in rows if r.driver.valid),
            "ours_solved": sum(1 for r in rows if r.ours.status == "solved"),
            "ours_valid": sum(1 for r in rows if r.ours.valid),
            "ours_invalid": sum(1 for r in rows if r.ours.valid is False),
            "driver_invalid": sum(1 for r in rows if r.driver.valid is False),
            "solved_by_driver_not_ours": sum(1 for r in both if r.ours.status != "solved"),
            "wrong_unsolvable": sum(1 for r in both if r.ours.status == "unsolvable"),
            "ours_median_s": _median([r.ours.time_s for r in rows]),
            "driver_median_s": _median([r.driver.time_s for r in rows]),
            "ratio_median": _median(ratios),
            "ratio_max": round(max(ratios), 3) if ratios else float("nan"),
            "tasks_over_2x": over2,
            # Over the tasks both planners solved with valid plans.
            "ours_total_length": sum(r.ours.length for r in pairs),
            "driver_total_length": sum(r.driver.length for r in pairs),
            "ours_total_cost": sum(r.ours.cost for r in pairs),
            "driver_total_cost": sum(r.driver.cost for r in pairs),
        }

    def to_json(self) -> dict[str, object]:
        return {
            "rows": [
                {
                    "task": r.task,
                    "ours": {k: v for k, v in asdict(r.ours).items() if k != "plan"},
                    "driver": {k: v for k, v in asdict(r.driver).items() if k != "plan"},
                    "ratio": round(r.ratio, 3),
                }
                for r in self.rows
            ],
            "summary": self.summary(),
        }


def _median(values: list[float]) -> float:
    return round(statistics.median(values), 4) if values else float("nan")


def find_tasks(folder: Path) -> list[SuiteTask]:
    """Domain/problem pairs under `folder` (and its sub-folders): a folder's `domain.pddl` with
    every other `.pddl` file beside it, or `X.pddl` with its own `X-domain.pddl`,
    `domain-X.pddl` or `domain_X.pddl`. Sorted by name."""
    tasks: list[SuiteTask] = []
    for sub in sorted({p.parent for p in folder.rglob("*.pddl")}):
        files = sorted(p for p in sub.glob("*.pddl"))
        shared = sub / "domain.pddl"
        own_domains = {p for p in files if "domain" in p.stem}
        for prob in files:
            if prob in own_domains:
                continue
            cands = [sub / f"{prob.stem}-domain.pddl", sub / f"domain-{prob.stem}.pddl"]
            cands.append(sub / f"domain_{prob.stem}.pddl")
            dom = next((c for c in cands if c.exists()), shared if shared.exists() else None)
            if dom is None:
                continue
            rel = prob.relative_to(folder)
            tasks.append(SuiteTask(str(rel.with_suffix("")), dom, prob))
    return tasks


def _env() -> dict[str, str]:
    env = dict(os.environ)
    env.pop("PYTHONDONTWRITEBYTECODE", None)
    return env


def _timed(cmd: list[str], timeout_s: float, cwd: str) -> tuple[int | None, str, float]:
    """Run `cmd`; (exit code or None on timeout, stdout, wall seconds)."""
    t0 = time.perf_counter()
    proc = subprocess.Popen(
        cmd,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        cwd=cwd,
        env=_env(),
        start_new_session=True,
    )
    try:
        out, err = proc.communicate(timeout=timeout_s)
        return proc.returncode, out + err, time.perf_counter() - t0
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, 9)
        proc.communicate()
        return None, "", time.perf_counter() - t0


def run_ours(task: SuiteTask, timeout_s: float, work: str) -> RunOutcome:
    """`metaskill plan --json` as its own process (the console script's entry point)."""
    cmd = [sys.executable, "-m", "metaskill.entry", "plan", "--domain", str(task.domain.resolve())]
    cmd += ["--problem", str(task.problem.resolve()), "--json", "--timeout", str(timeout_s)]
    code, out, wall = _timed(cmd, timeout_s + 5.0, work)
    if code is None:
        return RunOutcome("timeout", wall, message="killed")
    try:
        data = json.loads(out[out.index("{") : out.rindex("}") + 1])
    except ValueError:
        return RunOutcome("error", wall, message=out.strip()[-300:])
    plan = tuple(tuple(step) for step in data.get("plan", []))
    return RunOutcome(str(data["status"]), wall, plan, str(data.get("message", ""))[:300])


def run_driver(task: SuiteTask, timeout_s: float, work: str) -> RunOutcome:
    """Fast Downward's own driver with `--alias lama-first` on the original files."""
    driver = str(fast_downward_root() / "fast-downward.py")
    plan_file = Path(work) / "driver-plan"
    plan_file.unlink(missing_ok=True)
    cmd = [sys.executable, driver, "--alias", "lama-first", "--plan-file", str(plan_file)]
    cmd += [str(task.domain.resolve()), str(task.problem.resolve())]
    code, out, wall = _timed(cmd, timeout_s, work)
    if code is None:
        return RunOutcome("timeout", wall)
    if code == 0 and plan_file.exists():
        steps = []
        for line in plan_file.read_text().splitlines():
            line = line.strip()
            if line and not line.startswith(";"):
                steps.append(tuple(line.strip("()").split()))
        return RunOutcome("solved", wall, tuple(steps))
    if code in (10, 11):  # proved unsolvable (12, an incomplete search giving up, is not)
        return RunOutcome("unsolvable", wall)
    return RunOutcome("error", wall, message=f"exit {code}: {out.strip()[-300:]}")


def _validated(outcome: RunOutcome, task: SuiteTask) -> RunOutcome:
    if outcome.status != "solved":
        return outcome
    try:
        domain = parse_domain(task.domain.read_text())
        problem = parse_problem(task.problem.read_text(), domain)
    except PDDLError as exc:
        return replace(outcome, message=f"not validated: {exc}")
    v = validate_plan(domain, problem, outcome.plan)
    return replace(
        outcome,
        valid=v.valid,
        length=v.length,
        cost=v.cost,
        message=outcome.message if v.valid else v.message,
    )


def run_suite(
    folder: Path,
    timeout_s: float = 120.0,
    progress: Callable[[TaskRow, int, int], None] | None = None,
) -> SuiteReport:
    """Run every task of `folder` through both planners (ours first) and validate the plans."""
    tasks = find_tasks(folder)
    report = SuiteReport()
    with tempfile.TemporaryDirectory(prefix="metaskill-suite-") as work:
        for n, task in enumerate(tasks, 1):
            ours = _validated(run_ours(task, timeout_s, work), task)
            driver = _validated(run_driver(task, timeout_s, work), task)
            row = TaskRow(task.name, ours, driver)
            report.rows.append(row)
            if progress is not None:
                progress(row, n, len(tasks))
    return report
