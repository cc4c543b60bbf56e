"""The `metaskill` command line."""

from __future__ import annotations

import logging
import sys
from pathlib import Path
from typing import Annotated, Any

import typer

from metaskill.cli_common import emit, fail, load_domain, load_problem, read_plan, say


def _flags_without_a_type() -> None:
    """typer 0.29 shows `<bool>` beside on/off flags in help, as if they took a value; show
    nothing there (flags such as --json take none)."""
    from typer.core import TyperOption

    shown = getattr(TyperOption, "display_type_rich", None)
    if shown is None or getattr(shown, "_flags_fixed", False):
        return  # older typer shows flags as flags

    def display_type_rich(self: TyperOption, ctx: Any) -> str | None:
        if self.is_flag and not self.count:
            return None
        return shown(self, ctx)

    display_type_rich._flags_fixed = True  # type: ignore[attr-defined]
    setattr(TyperOption, "display_type_rich", display_type_rich)  # noqa: B010


_flags_without_a_type()

app = typer.Typer(
    help="A mobile manipulator that extends its own symbolic skill set.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)
bench_app = typer.Typer(help="Benchmarks that print numbers.", no_args_is_help=True)
app.add_typer(bench_app, name="bench")


@app.callback()
def _main(
    verbose: Annotated[bool, typer.Option("--verbose", "-v", help="Log debug messages.")] = False,
) -> None:
    logging.basicConfig(
        level=logging.DEBUG if verbose else logging.WARNING,
        format="%(asctime)s %(levelname)s %(name)s: %(message)s",
        stream=sys.stderr,
    )


@app.command()
def plan(
    domain: Annotated[Path, typer.Option(help="PDDL domain file.")],
    problem: Annotated[Path, typer.Option(help="PDDL problem file.")],
    planner: Annotated[str, typer.Option(help="Planner name (see `metaskill planners`).")] = (
        "fast-downward"
    ),
    timeout: Annotated[float, typer.Option(help="Seconds before giving up.", min=0.01)] = 60.0,
    as_json: Annotated[bool, typer.Option("--json", help="Print JSON.")] = False,
) -> None:
    """Plan for a PDDL domain and problem and print the plan."""
    from workers.planning import PlanningTask, make_planner

    dom = load_domain(domain)
    prob = load_problem(problem, dom)
    try:
        p = make_planner(planner, cache=False)
    except KeyError as exc:
        fail(str(exc.args[0]))
    try:
        result = p.solve(PlanningTask(dom, prob.objects, prob.init, prob.goal), timeout)
    finally:
        p.close()
    if as_json:
        emit(result.to_json())
    else:
        if result.solved:
            for step in result.plan:
                say("(" + " ".join(step) + ")")
            say(f"; {len(result.plan)} steps, {result.time_s:.3f} s")
        else:
            say(f"; {result.status.value}: {result.message}".rstrip(": "))
    if not result.solved:
        raise typer.Exit(1)


@app.command()
def planners() -> None:
    """List the planners that can be chosen by name."""
    from workers.planning import available_planners

    for name in available_planners():
        say(name)


@app.command()
def simulate(
    domain: Annotated[Path, typer.Option(help="Ground-truth PDDL domain.")],
    problem: Annotated[Path, typer.Option(help="PDDL problem (initial state and goal).")],
    plan_file: Annotated[Path, typer.Option("--plan", help="Plan file: (action arg ...) lines.")],
    as_json: Annotated[bool, typer.Option("--json", help="Print JSON.")] = False,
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
        "success": failed_at is None,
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
    as_json: Annotated[bool, typer.Option("--json", help="Print JSON.")] = False,
) -> None:
    """Planner latency on a sequence-completion-like workload: the test domains in tests/pddl
    (with --ipc-dir also rovers and logistics)."""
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


def _register_command_modules() -> None:
    import importlib

    from metaskill.commands import COMMAND_MODULES

    for module in COMMAND_MODULES:
        importlib.import_module(f"metaskill.commands.{module}").register(app, bench_app)


_register_command_modules()


def main() -> None:
    """Console-script entry point."""
    app()


if __name__ == "__main__":
    main()
