"""The paper's evaluation: a grid of (method, scenario, seed) runs, resumable, in parallel.

Every run starts from a fresh scene and from its scenario's prior knowledge (made once by
running the prior scenario, stored under `<out>/priors/`, and loaded before every run). Results
go to `<out>/results.jsonl`, one line per run, appended as runs finish; a second invocation
skips the runs already there. `report` writes `table.md` and `figure.png`.
"""

from __future__ import annotations

import json
import logging
import multiprocessing as mp
import resource
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from domains_store.defaults import DEFAULT_CLOCK
from domains_store.methods import DEFAULT_METHOD, get_method
from domains_store.outcomes import JobOutcome
from workers.explore.api import Demonstration

log = logging.getLogger(__name__)

#: The scenarios of the paper's Table I plus the running example.
PAPER_SCENARIOS = ("a", "b", "c1", "c2", "c3", "c4", "d1", "d2", "e")


@dataclass(frozen=True, order=True)
class Cell:
    """One run of the grid."""

    scenario: str
    method: str
    seed: int

    @property
    def key(self) -> tuple[str, str, int]:
        return (self.method, self.scenario, self.seed)


def grid(methods: Sequence[str], scenarios: Sequence[str], runs: int, seed0: int = 0) -> list[Cell]:
    """All cells, scenario-major; seeds seed0 .. seed0 + runs - 1."""
    return [Cell(sc, m, seed0 + i) for sc in scenarios for m in methods for i in range(runs)]


def read_results(path: Path) -> list[dict[str, Any]]:
    """The rows of a results file (a missing file has none; a torn last line is ignored)."""
    if not path.exists():
        return []
    rows = []
    for line in path.read_text().splitlines():
        line = line.strip()
        if not line:
            continue
        try:
            rows.append(json.loads(line))
        except json.JSONDecodeError:
            log.warning("ignoring a torn line in %s", path)
    return rows


@dataclass(frozen=True)
class ScenarioRun:
    """What a run needs of a scenario of the table."""

    id: str
    scene: str
    variant: str | None
    goal: str
    l_max: int
    prior: str | None
    demonstration: Demonstration | None


def scenario_run(scenario_id: str) -> ScenarioRun:
    """The scenario `scenario_id` of the table (UnknownScenario, a KeyError, if none)."""
    from scenarios.table import get_scenario

    sc = get_scenario(scenario_id)
    demo = Demonstration(tuple(sc.demo.skills), tuple(dict(p) for p in sc.demo.params))
    return ScenarioRun(sc.id, sc.scene, sc.variant, sc.goal, sc.l_max, sc.prior, demo)


_scenario = scenario_run


def prior_path(out: Path, scenario_id: str) -> Path:
    return out / "priors" / f"{scenario_id}.json"


def make_prior(out: Path, scenario_id: str, budget_s: float, attempts: int = 5) -> Path:
    """The knowledge base after solving `scenario_id` (with its own prior first), made once
    with the demonstration variant (OD) and stored; later calls return the stored file."""
    from domains_store.pddl_parse import parse_literals
    from domains_store.serialize import dumps, loads
    from workers.explore.api import GoalRequest, run_goal
    from workers.worlds import open_scene

    path = prior_path(out, scenario_id)
    if path.exists():
        return path
    sc = _scenario(scenario_id)
    path.parent.mkdir(parents=True, exist_ok=True)
    for seed in range(attempts):
        world, kb = open_scene(sc.scene, sc.variant, seed, pictures=False)
        try:
            if sc.prior:
                kb = loads(make_prior(out, sc.prior, budget_s).read_text())
            demo = sc.demonstration
            outcome = run_goal(
                kb,
                world,
                GoalRequest(
                    tuple(parse_literals(sc.goal)),
                    method="OD" if demo else DEFAULT_METHOD,
                    budget_s=budget_s,
                    seed=seed,
                    demonstration=demo,
                    l_max=sc.l_max,
                    variant=sc.variant or "",
                ),
            )
        finally:
            world.close()
        # The paper's prior: the knowledge after the prior scenario was learned (verified).
        if outcome.status == JobOutcome.LEARNED:
            tmp = path.with_suffix(".tmp")
            tmp.write_text(dumps(outcome.kb))
            tmp.replace(path)
            log.info("prior for %s made with seed %d", scenario_id, seed)
            return path
    raise RuntimeError(f"could not make the prior knowledge of scenario {scenario_id}")


def prior_of(scenario_id: str, priors: dict[str, str | None] | None = None) -> str | None:
    """The scenario whose knowledge `scenario_id` starts from: `priors` overrides the table
    (None there: no prior)."""
    if priors is not None and scenario_id in priors:
        return priors[scenario_id]
    return _scenario(scenario_id).prior


def run_cell(
    cell: Cell,
    budget_s: float,
    out: str,
    prior: dict[str, Any] | None = None,
    on_event: Callable[[dict[str, object]], None] | None = None,
    priors: dict[str, str | None] | None = None,
    clock: str = DEFAULT_CLOCK,
) -> dict[str, Any]:
    """Run one cell from a fresh scene and its prior knowledge (`prior`, or the stored file
    under `out` of the scenario `prior_of` names), its budget counted on `clock` (see
    `GoalRequest.clock`); returns its result row. `on_event` gets the exploration's events."""
    from domains_store.pddl_parse import parse_literals
    from domains_store.serialize import kb_from_dict, loads
    from workers.explore.api import GoalRequest, run_goal
    from workers.worlds import open_scene

    sc = _scenario(cell.scenario)
    _reset_peak_rss()
    t0 = time.perf_counter()
    world, kb = open_scene(sc.scene, sc.variant, cell.seed, pictures=False)
    try:
        scene_kb = kb
        prior_name = prior_of(cell.scenario, priors)
        if prior is not None:
            kb = kb_from_dict(prior)
        elif prior_name:
            kb = loads(prior_path(Path(out), prior_name).read_text())
        demo = sc.demonstration if get_method(cell.method).use_demonstration else None
        request = GoalRequest(
            tuple(parse_literals(sc.goal)),
            method=cell.method,
            budget_s=budget_s,
            seed=cell.seed,
            demonstration=demo,
            l_max=sc.l_max,
            variant=sc.variant or "",
            clock=clock,
        )
        outcome = run_goal(kb, world, request, on_event=on_event, scene_kb=scene_kb)
    finally:
        world.close()
    m = outcome.metrics
    return {
        "method": cell.method,
        "scenario": cell.scenario,
        "seed": cell.seed,
        "prior": prior_name,
        "budget_s": budget_s,
        "clock": clock,
        # ours succeed when they learn (the paper's definition); MCTS when it reaches the goal
        "success": outcome.success,
        "reached": bool(outcome.to_json()["reached"]),
        "learned": outcome.status == JobOutcome.LEARNED,
        "status": outcome.status,
        "time_to_success_s": m.get("time_to_success_s") if outcome.success else None,
        "wall_s": round(time.perf_counter() - t0, 4),
        "time_s": m.get("time_s"),
        "sim_time_s": m.get("sim_time_s", 0.0),
        "execution_s": m.get("t_execution", 0.0),
        "planner_s": m.get("t_planner", 0.0),
        "iterations": m.get("iterations", 0),
        "planner_calls": m.get("planner_calls", 0),
        "new_actions": outcome.new_actions,
        "solved_by_planning_after": outcome.solved_by_planning_after,
        # peak resident memory of this process during this run (its peak is reset as the run
        # starts; where it cannot be, the process's peak so far, a run's own with --jobs > 1:
        # a fresh process each), as /usr/bin/time's %M, and of its finished children (the
        # planner's processes)
        "peak_rss_mib": _peak_rss_mib(resource.RUSAGE_SELF),
        "planner_peak_rss_mib": _peak_rss_mib(resource.RUSAGE_CHILDREN),
    }


def _peak_rss_mib(who: int) -> float:
    return round(resource.getrusage(who).ru_maxrss / 1024, 1)  # Linux: kB


def _reset_peak_rss() -> bool:
    """Reset this process's peak resident memory to what it holds now (Linux: `5` written to
    /proc/self/clear_refs), so `ru_maxrss` then tells the peak of what follows, not of the
    runs before it in the same process. False where that is not possible."""
    try:
        with open("/proc/self/clear_refs", "w") as fh:
            fh.write("5")
    except OSError:
        return False
    return True


def _run_cell_args(
    args: tuple[Cell, float, str, dict[str, str | None] | None, str],
) -> dict[str, Any]:
    cell, budget_s, out, priors, clock = args
    return run_cell(cell, budget_s, out, priors=priors, clock=clock)


def run_cell_job(
    scenario: str,
    method: str,
    seed: int,
    budget_s: float,
    prior: dict[str, Any] | None,
    clock: str = DEFAULT_CLOCK,
) -> dict[str, Any]:
    """RQ entry point for one cell: JSON in (the prior knowledge travels with the job, so any
    machine can run it), JSON out."""
    return run_cell(Cell(scenario, method, seed), budget_s, ".", prior, clock=clock)


def _todo(cells: Iterable[Cell], results: Path) -> list[Cell]:
    done = {
        (r["method"], r["scenario"], r["seed"])
        for r in read_results(results)
        if r.get("status") != "error"
    }
    return [c for c in cells if c.key not in done]


def run_grid_queued(
    cells: Iterable[Cell],
    budget_s: float,
    out: Path,
    queue: Any,
    on_row: Callable[[dict[str, Any]], None] | None = None,
    poll_s: float = 0.5,
    margin_s: float = 120.0,
    clock: str = DEFAULT_CLOCK,
) -> list[dict[str, Any]]:
    """Like `run_grid`, but as RQ jobs on `queue` (an rq.Queue with the JSON serializer) for
    any number of `metaskill worker` processes, on this machine or others. Waits for them and
    appends each row as its job finishes; a job that fails is recorded as an error row (which
    a later invocation runs again)."""
    from domains_store.serialize import loads

    out.mkdir(parents=True, exist_ok=True)
    results = out / "results.jsonl"
    todo = _todo(cells, results)
    priors: dict[str, dict[str, Any]] = {}
    for sc in sorted({c.scenario for c in todo}):
        prior = _scenario(sc).prior
        if prior and prior not in priors:
            from domains_store.serialize import kb_to_dict

            path = make_prior(out, prior, max(budget_s, 300.0))
            priors[prior] = kb_to_dict(loads(path.read_text()))
    pending = {}
    for c in todo:
        prior_name = _scenario(c.scenario).prior
        job = queue.enqueue_call(
            "workers.bench.explore.run_cell_job",
            args=(c.scenario, c.method, c.seed, budget_s, priors.get(prior_name or ""), clock),
            # a CPU-second budget takes longer than as many seconds on a loaded worker
            timeout=int(budget_s * (1 if clock == DEFAULT_CLOCK else 3) + margin_s),
            result_ttl=24 * 3600,
            failure_ttl=24 * 3600,
        )
        pending[job.id] = (c, job)
    with results.open("a") as fh:
        while pending:
            for jid, (c, job) in list(pending.items()):
                status = job.get_status(refresh=True)
                if status == "finished":
                    row = job.return_value()
                elif status in ("failed", "stopped", "canceled"):
                    row = {
                        "method": c.method,
                        "scenario": c.scenario,
                        "seed": c.seed,
                        "status": "error",
                        "success": False,
                        "time_to_success_s": None,
                        "budget_s": budget_s,
                        "clock": clock,
                        "error": str(status),
                    }
                else:
                    continue
                del pending[jid]
                fh.write(json.dumps(row) + "\n")
                fh.flush()
                if on_row is not None:
                    on_row(row)
            if pending:
                time.sleep(poll_s)
    return read_results(results)


def run_grid(
    cells: Iterable[Cell],
    budget_s: float,
    out: Path,
    jobs: int = 1,
    on_row: Callable[[dict[str, Any]], None] | None = None,
    on_cell: Callable[[Cell], Callable[[dict[str, object]], None]] | None = None,
    priors: dict[str, str | None] | None = None,
    clock: str = DEFAULT_CLOCK,
) -> list[dict[str, Any]]:
    """Run the cells not yet in `<out>/results.jsonl`, `jobs` at a time in separate processes
    (each builds its own scene), appending each row as it finishes; `priors` overrides the
    table's prior of a scenario; `clock` is what each run's budget counts. Returns all rows.
    With one job, `on_cell(cell)` is called as a cell starts and returns the callback for its
    events."""
    out.mkdir(parents=True, exist_ok=True)
    results = out / "results.jsonl"
    todo = _todo(cells, results)
    for sc in sorted({c.scenario for c in todo}):
        prior = prior_of(sc, priors)
        if prior:
            make_prior(out, prior, max(budget_s, 300.0))
    with results.open("a") as fh:

        def record(row: dict[str, Any]) -> None:
            fh.write(json.dumps(row) + "\n")
            fh.flush()
            if on_row is not None:
                on_row(row)

        if jobs <= 1:
            for c in todo:
                on_event = on_cell(c) if on_cell is not None else None
                record(
                    run_cell(c, budget_s, str(out), on_event=on_event, priors=priors, clock=clock)
                )
        else:
            ctx = mp.get_context("spawn")  # PyBullet and the planner want clean processes
            with ctx.Pool(jobs, maxtasksperchild=1) as pool:
                args = [(c, budget_s, str(out), priors, clock) for c in todo]
                for row in pool.imap_unordered(_run_cell_args, args):
                    record(row)
                pool.close()  # let the last workers exit on their own, not terminated mid-send
                pool.join()
    return read_results(results)


def write_report(
    out: Path, methods: Sequence[str], scenarios: Sequence[str], budget_s: float
) -> list[dict[str, Any]]:
    """`table.md` (with the ratios against MCTS when it ran) and `figure.png` from the results;
    returns the summary per (scenario, method)."""
    from workers.bench.report import figure, markdown_table, ratios_vs, summarize

    rows = read_results(out / "results.jsonl")
    rows = [r for r in rows if r["method"] in methods and r["scenario"] in scenarios]
    summary = summarize(rows, methods, scenarios)
    text = markdown_table(summary)
    if "MCTS" in methods:
        text += (
            "\n| method | scenarios (MCTS succeeds) | success rate / MCTS | median time / MCTS |\n"
        )
        text += "| --- | --- | --- | --- |\n"
        for r in ratios_vs(summary, "MCTS"):
            text += (
                f"| {r['method']} | {r['scenarios']} | {r['success_ratio']:.2f} | "
                f"{r['time_ratio']:.2f} |\n"
            )
    (out / "table.md").write_text(text)
    figure(rows, methods, scenarios, out / "figure.png", budget_s)
    return summary
