"""`metaskill plan`, `planners`, `methods`, `simulate` and `bench planner`: planning and plans
in the physics-free world."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from domains_store.defaults import DEFAULT_PLANNER
from metaskill.cli_common import emit, fail, load_domain, load_problem, log, read_plan, say
from metaskill.commands.options import JsonOpt
from metaskill.plan_command import DEFAULT_TIMEOUT_S

app = typer.Typer()
bench_app = typer.Typer()


@app.command()
def plan(
    domain: Annotated[Path, typer.Option(help="PDDL domain file.")],
    problem: Annotated[Path, typer.Option(help="PDDL problem file.")],
    planner: Annotated[str, typer.Option(help="Planner name (see `metaskill planners`).")] = (
        DEFAULT_PLANNER
    ),
    timeout: Annotated[
        float, typer.Option(help="Seconds for reading, grounding and search.", min=0.01)
    ] = DEFAULT_TIMEOUT_S,
    as_json: JsonOpt = False,
) -> None:
    """Plan for a PDDL domain and problem and print the plan."""
    from metaskill.plan_command import run_plan

    code = run_plan(domain, problem, planner, timeout, as_json)
    if code:
        raise typer.Exit(code)


@app.command()
def planners() -> None:
    """List the planners that can be chosen by name."""
    from workers.planning import available_planners

    for name in available_planners():
        say(name)


@app.command()
def methods() -> None:
    """List the methods a goal can be reached with (`metaskill explore --method`), and what
    each is."""
    from domains_store.methods import METHODS

    for name, spec in METHODS.items():
        say(f"{name:5} {spec.description}")


@app.command()
def simulate(
    domain: Annotated[Path, typer.Option(help="Ground-truth PDDL domain.")],
    problem: Annotated[Path, typer.Option(help="PDDL problem (initial state and goal).")],
    plan_file: Annotated[Path, typer.Option("--plan", help="Plan file: (action arg ...) lines.")],
    as_json: JsonOpt = False,
) -> None:
    """Execute a plan in the physics-free world; report the first failing step."""
    from workers.symbolic.world import SymbolicWorld

    dom = load_domain(domain)
    prob = load_problem(problem, dom)
    steps = read_plan(plan_file)
    world = SymbolicWorld(dom, prob)
    failed_at: int | None = None
    reason = ""
    for i, step in enumerate(steps):
        res = world.execute(step[0], step[1:])
        if not res.success:
            failed_at, reason = i, res.reason
            break
    state = world.state()
    goal_reached = failed_at is None and all(lit.holds_in(state) for lit in prob.goal)
    out = {
        # a plan succeeds when every step ran and the goal holds at the end
        "success": goal_reached,
        "steps_ok": failed_at is None,
        "goal_reached": goal_reached,
        "steps_executed": len(steps) if failed_at is None else failed_at,
        "failed_step": None
        if failed_at is None
        else {"index": failed_at, "step": list(steps[failed_at]), "reason": reason},
    }
    if as_json:
        emit(out)
    elif failed_at is None:
        say(f"all {len(steps)} steps executed; goal {'reached' if goal_reached else 'NOT reached'}")
    else:
        say(f"step {failed_at + 1} ({' '.join(steps[failed_at])}) failed: {reason}")
    if not goal_reached:
        raise typer.Exit(1)


@bench_app.command("planner")
def bench_planner(
    calls: Annotated[int, typer.Option(help="Planner calls per configuration.", min=10)] = 500,
    driver_calls: Annotated[
        int, typer.Option(help="Calls through the plain driver (slow).", min=1)
    ] = 60,
    seed: Annotated[int, typer.Option(help="Random seed of the workload.")] = 0,
    ipc_dir: Annotated[
        Path | None,
        typer.Option(help="Add rovers and logistics from this IPC folder to the workload."),
    ] = None,
    suite: Annotated[
        Path | None,
        typer.Option(
            help="Instead: run every domain/problem pair in this folder through `metaskill plan` "
            "and Fast Downward's driver, validate both plans, print a table."
        ),
    ] = None,
    timeout: Annotated[
        float, typer.Option(help="Seconds per task and planner (with --suite).", min=1.0)
    ] = 120.0,
    as_json: JsonOpt = False,
) -> None:
    """Planner latency on a sequence-completion-like workload: the test domains in tests/pddl
    (with --ipc-dir also rovers and logistics); or with --suite, every task of a folder
    against Fast Downward's driver."""
    if suite is not None:
        _bench_planner_suite(suite, timeout, as_json)
        return
    from metaskill.progress import ProgressLine, wanted
    from workers.bench.planner import run_planner_benchmark

    if ipc_dir is not None and not ipc_dir.is_dir():
        fail(f"--ipc-dir {ipc_dir} is not a folder")
    total = 2 * calls + min(driver_calls, calls)
    # drawn between calls, in this thread: no drawing thread disturbs the timings
    line = ProgressLine(wanted(as_json), "planner calls", total, "calls", auto_refresh=False)
    try:
        with line:
            report = run_planner_benchmark(
                ipc_dir,
                calls=calls,
                driver_calls=driver_calls,
                seed=seed,
                on_call=lambda name: line.update(description=name, advance=1),
            )
    except FileNotFoundError as exc:
        fail(str(exc))
    if as_json:
        emit(report)
    else:
        for k, v in report.items():
            say(f"{k:24s} {v}")


def _bench_planner_suite(folder: Path, timeout: float, as_json: bool) -> None:
    from workers.bench.planner_suite import TaskRow, find_tasks, run_suite

    if not folder.is_dir():
        fail(f"suite folder {folder} not found")
    if not find_tasks(folder):
        fail(f"no domain/problem pairs in {folder}")

    def cell(o: object) -> str:
        from workers.bench.planner_suite import RunOutcome

        assert isinstance(o, RunOutcome)
        valid = {True: "valid", False: "INVALID", None: "-"}[o.valid]
        size = f"{o.length}/{o.cost}" if o.status == "solved" else "-"
        return f"{o.status:10s} {valid:7s} {size:>9s} {o.time_s:8.3f}"

    def progress(row: TaskRow, n: int, total: int) -> None:
        if not as_json:
            say(
                f"{n:3d}/{total} {row.task:40s} {cell(row.ours)} | {cell(row.driver)} | "
                f"{row.ratio:6.2f}"
            )
        else:
            log.info("%d/%d %s", n, total, row.task)

    if not as_json:
        say(
            f"{'':8s}{'task':40s} {'ours: status':10s} {'valid':7s} {'len/cost':>9s} "
            f"{'time s':>8s} | driver (lama-first) ... | ratio"
        )
    report = run_suite(folder, timeout, progress)
    if as_json:
        emit(report.to_json())
    else:
        say("summary:")
        for k, v in report.summary().items():
            say(f"  {k:28s} {v}")
