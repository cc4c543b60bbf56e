"""`metaskill explore`: reach a goal, exploring and extending the domain if planning fails."""

from __future__ import annotations

import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer

from domains_store.defaults import (
    DEFAULT_BUDGET_S,
    DEFAULT_CLOCK,
    DEFAULT_L_MAX,
    DEFAULT_SCENE,
    MAX_L_MAX,
)
from domains_store.methods import DEFAULT_METHOD, METHOD_NAMES, METHODS, method_choices
from domains_store.outcomes import JobOutcome
from metaskill.cli_common import (
    check_clock,
    emit,
    fail,
    load_domain,
    load_problem,
    log,
    read_text,
    say,
)
from metaskill.commands import resolve
from metaskill.commands.options import ClockOpt, JsonOpt, ScenarioIdsOpt, ScenarioOpt, SeedOpt
from metaskill.progress import ProgressLine, wanted

if TYPE_CHECKING:
    from domains_store.model import KnowledgeBase
    from workers.bench.explore import Cell, ScenarioRun
    from workers.explore.api import Demonstration, GoalOutcome, GoalRequest
    from workers.world import World


def explore_progress(line: ProgressLine, budget: float) -> Callable[[dict[str, object]], None]:
    """An exploration event callback (`run_goal`'s `on_event`) that keeps `line` up to date:
    the phase, the iteration, the seconds spent of the budget."""
    t0 = time.monotonic()

    def on_event(e: dict[str, object]) -> None:
        kind = e.get("type")
        phase = e.get("phase")
        upd: dict[str, object] = {}
        if kind == "planning":
            upd["description"] = "planning"
        elif kind == "exploring":
            upd["description"] = f"exploring ({e.get('case')})"
        elif isinstance(phase, str):
            upd["description"] = phase
        if isinstance(e.get("n"), int):
            upd["it"] = e["n"]
        line.update(completed=min(time.monotonic() - t0, budget), **upd)  # type: ignore[arg-type]

    return on_event


def _uses_demonstration(method: str) -> bool:
    """True if `method` is a known method that explores from a demonstration."""
    spec = METHODS.get(method.upper())
    return spec is not None and spec.use_demonstration


app = typer.Typer()
bench_app = typer.Typer()


@app.command()
def explore(
    goal: Annotated[
        str | None, typer.Option(help='Goal literals, e.g. "(inside container2 lego)".')
    ] = None,
    scenario: ScenarioOpt = None,
    scene: Annotated[
        str, typer.Option(help="Scene name (see `metaskill scenes`).")
    ] = DEFAULT_SCENE,
    world: Annotated[str, typer.Option(help="'scene' or 'pddl' (physics-free files).")] = "scene",
    truth: Annotated[Path | None, typer.Option(help="pddl world: ground-truth domain.")] = None,
    problem: Annotated[Path | None, typer.Option(help="pddl world: problem file.")] = None,
    domain: Annotated[
        Path | None, typer.Option(help="pddl world: the robot's (damaged) domain.")
    ] = None,
    method: Annotated[str, typer.Option(help=f"{method_choices()}.")] = DEFAULT_METHOD,
    budget: Annotated[float, typer.Option(help="Seconds of exploration.", min=0.1)] = (
        DEFAULT_BUDGET_S
    ),
    seed: SeedOpt = 0,
    clock: ClockOpt = DEFAULT_CLOCK,
    l_max: Annotated[
        int | None, typer.Option("--l-max", help="Maximum key actions.", min=1, max=MAX_L_MAX)
    ] = None,
    prior: Annotated[Path | None, typer.Option(help="Start from this knowledge base.")] = None,
    out: Annotated[
        Path | None, typer.Option(help="Write the resulting knowledge base (JSON).")
    ] = None,
    plan_out: Annotated[
        Path | None,
        typer.Option(help="Write the final plan, one (action arg ...) per line."),
    ] = None,
    demo: Annotated[
        str | None, typer.Option(help='Demonstration, e.g. "place obj=lid1; place obj=cube1".')
    ] = None,
    as_json: JsonOpt = False,
    portfolio: Annotated[
        int,
        typer.Option(
            help="Explore with this many processes at once, seeds --seed, --seed+1, ...: "
            "the first that learns wins, the others are stopped.",
            min=1,
            max=16,
        ),
    ] = 1,
) -> None:
    """Reach a goal by planning, exploring and extending the domain when planning fails."""
    if portfolio > 1:
        from metaskill.portfolio import run_portfolio

        code = run_portfolio(sys.argv[1:], portfolio, seed, out, plan_out, as_json)
        raise typer.Exit(code)
    from workers.explore.api import run_goal

    demonstration: Demonstration | None = None
    variant: str | None = None
    lmax = l_max
    if scenario is not None:
        sc = _scenario_run(scenario)
        scene, variant, goal, lmax = sc.scene, sc.variant, goal or sc.goal, lmax or sc.l_max
        if demo is None and _uses_demonstration(method):
            demonstration = sc.demonstration
    w, kb, files_goal = _open_world(world, scene, variant, seed, truth, problem, domain)
    goal = goal if goal is not None else files_goal
    kb, scene_kb = _with_prior(prior, kb, world)
    if goal is None:
        fail("give --goal or --scenario")
    request = _goal_request(
        goal, kb, demo, demonstration, method, clock, budget, seed, lmax, variant
    )
    line = ProgressLine(wanted(as_json), "planning", total=budget, unit="s", it=0)
    try:
        with line:
            outcome = run_goal(
                kb, w, request, on_event=explore_progress(line, budget), scene_kb=scene_kb
            )
    finally:
        w.close()
    _report_outcome(outcome, out, plan_out, as_json)
    if not outcome.success:
        raise typer.Exit(1)


def _scenario_run(scenario_id: str, what: str = "") -> ScenarioRun:
    """The run of scenario `scenario_id` (`workers.bench.explore.scenario_run`); exits with
    `what` before the error if there is none."""
    from workers.bench.explore import scenario_run

    try:
        return scenario_run(scenario_id)
    except KeyError as exc:
        fail(f"{what}{exc.args[0]}")


def _open_world(
    world: str,
    scene: str,
    variant: str | None,
    seed: int,
    truth: Path | None,
    problem: Path | None,
    domain: Path | None,
) -> tuple[World, KnowledgeBase, str | None]:
    """(world, the robot's knowledge, the problem file's goal or None) of `--world`: a scene
    in `variant`, or the physics-free world of PDDL files; exits if they do not load."""
    from domains_store.model import KnowledgeBase

    if world == "pddl":
        if truth is None or problem is None:
            fail("--world pddl needs --truth and --problem")
        from scenarios.catalog import FILES_SCENE
        from workers.symbolic.world import SymbolicWorld

        truth_domain = load_domain(truth)
        prob = load_problem(problem, truth_domain)
        robot_domain = load_domain(domain) if domain is not None else truth_domain
        kb = KnowledgeBase(robot_domain, prob.objects, scene=FILES_SCENE)
        goal = " ".join(str(g) for g in prob.goal)
        return SymbolicWorld(truth_domain, prob), kb, goal
    if world == "scene":
        from scenarios.catalog import UnknownScene
        from workers.worlds import open_scene

        try:
            w, kb = open_scene(scene, variant, seed, pictures=False)
        except UnknownScene as exc:
            fail(str(exc.args[0]))
        return w, kb, None
    fail(f"unknown world {world!r}: use 'scene' or 'pddl'")


def _with_prior(
    prior: Path | None, kb: KnowledgeBase, world: str
) -> tuple[KnowledgeBase, KnowledgeBase | None]:
    """(knowledge to start from, the scene's own knowledge or None): the knowledge base in
    file `prior`, acting on the objects of this scene (variant), or `kb` if there is none."""
    if prior is None:
        return kb, None
    from domains_store.serialize import loads

    try:
        learned = loads(read_text(prior, "knowledge base"))
    except (ValueError, KeyError) as exc:
        fail(f"{prior}: not a knowledge base ({exc})")
    return learned, kb if world == "scene" else None


def _goal_request(
    goal: str,
    kb: KnowledgeBase,
    demo: str | None,
    demonstration: Demonstration | None,
    method: str,
    clock: str,
    budget: float,
    seed: int,
    lmax: int | None,
    variant: str | None,
) -> GoalRequest:
    """The request to reach `goal` with `kb`, with the demonstration `demo` (if given, else
    `demonstration`); exits if the goal, the demonstration, the method or the clock is not
    valid."""
    from domains_store.validation import Invalid, parse_goal
    from workers.explore.api import Demonstration, GoalRequest

    try:
        literals = parse_goal(goal, kb)
    except Invalid as exc:
        fail(str(exc))
    if demo is not None:
        try:
            demonstration = Demonstration.parse(demo)
            demonstration.check(kb)
        except ValueError as exc:
            fail(f"demonstration: {exc}")
    if method.upper() not in METHODS:
        fail(f"unknown method {method!r}; use {method_choices()}")
    check_clock(clock)
    return GoalRequest(
        literals,
        method=method.upper(),
        budget_s=budget,
        seed=seed,
        demonstration=demonstration,
        l_max=lmax or DEFAULT_L_MAX,
        variant=variant or "",
        clock=clock,
    )


def _report_outcome(
    outcome: GoalOutcome, out: Path | None, plan_out: Path | None, as_json: bool
) -> None:
    """Before: `outcome` is a finished `run_goal`'s. After: the knowledge is in `out` and
    the plan in `plan_out` (where given), and the outcome with the new actions' PDDL is on
    stdout (JSON with `as_json`)."""
    from domains_store.pddl_render import render_action
    from domains_store.serialize import dumps

    if out is not None:
        out.write_text(dumps(outcome.kb))
    if plan_out is not None:
        plan_out.write_text("".join("(" + " ".join(s) + ")\n" for s in outcome.plan))
    new_pddl = [
        render_action(outcome.kb.domain.action(n), outcome.kb.domain.meta_action(n))
        for n in outcome.new_actions
    ]
    if as_json:
        emit(
            {
                "success": outcome.success,
                "status": outcome.status,
                "time_s": outcome.metrics.get("time_s"),
                "time_to_success_s": outcome.metrics.get("time_to_success_s"),
                "iterations": outcome.metrics.get("iterations", 0),
                "planner_calls": outcome.metrics.get("planner_calls", 0),
                "sim_time_s": outcome.metrics.get("sim_time_s", 0.0),
                "new_actions": outcome.new_actions,
                "changed_actions": outcome.changed_actions,
                "solved_by_planning_after": outcome.solved_by_planning_after,
                "reached": outcome.to_json()["reached"],
                "learned": outcome.status == JobOutcome.LEARNED,
                "checks": outcome.checks,
                "counters": outcome.metrics,
                "plan": [list(s) for s in outcome.plan],
                "new_actions_pddl": new_pddl,
                "message": outcome.message,
            }
        )
        return
    say(f"{outcome.status}: {outcome.message}")
    for text in new_pddl:
        say(text)
    if outcome.plan:
        say("plan:")
        for step in outcome.plan:
            say("  (" + " ".join(step) + ")")


@bench_app.command("explore")
def bench_explore(
    methods: Annotated[str, typer.Option(help="Comma-separated methods.")] = ",".join(METHOD_NAMES),
    scenarios: ScenarioIdsOpt = "a,b,c1,c2,c3,c4,d1,d2,e",
    scene: Annotated[
        list[str] | None,
        typer.Option(
            "--scene",
            help="Every scenario of this scene's table instead of --scenarios (repeatable: "
            "several scenes in one run).",
        ),
    ] = None,
    runs: Annotated[int, typer.Option(help="Runs (seeds) per method and scenario.", min=1)] = 3,
    budget: Annotated[float, typer.Option(help="Seconds per run.", min=0.1)] = DEFAULT_BUDGET_S,
    jobs: Annotated[int, typer.Option(help="Local processes.", min=1)] = 1,
    seed0: Annotated[int, typer.Option(help="First seed.")] = 0,
    clock: ClockOpt = DEFAULT_CLOCK,
    out: Annotated[Path, typer.Option(help="Output folder.")] = Path("runs/bench"),
    queue: Annotated[
        bool,
        typer.Option(
            "--queue", help="Run as RQ jobs for `metaskill worker` processes (REDIS_URL)."
        ),
    ] = False,
    priors: Annotated[
        str | None,
        typer.Option(help="Override the table's priors, e.g. 'b=c1,c2=none' (use another --out)."),
    ] = None,
    as_json: Annotated[
        bool, typer.Option("--json", help="Print the summary as JSON, not the table.")
    ] = False,
) -> None:
    """Run the paper's evaluation grid (resumable): results.jsonl, table.md, figure.png."""
    from workers.bench.explore import grid, write_report

    method_list = [m.upper() for m in resolve.comma_list(methods)]
    scenario_list = [s.lower() for s in resolve.comma_list(scenarios)]
    if scene:
        scenario_list = [
            sc
            for name in scene
            for sc in resolve.table_ids(name, "scene {scene} has no scenario table")
        ]
    for m in method_list:
        if m not in METHODS:
            fail(f"unknown method {m!r}")
    check_clock(clock)
    for sc in scenario_list:
        _scenario_run(sc)
    prior_map = _prior_map(priors)
    if queue and prior_map:
        fail("--priors works with local runs only")
    cells = grid(method_list, scenario_list, runs, seed0)
    _run_cells(cells, budget, out, clock, as_json, jobs=jobs, queue=queue, priors=prior_map)
    summary = write_report(out, method_list, scenario_list, budget)
    if as_json:
        emit(
            {
                "results": str(out / "results.jsonl"),
                "table": str(out / "table.md"),
                "figure": str(out / "figure.png"),
                "summary": [
                    {k: None if isinstance(v, float) and v != v else v for k, v in r.items()}
                    for r in summary
                ],  # NaN (no success) is null in JSON
            }
        )
        return
    say((out / "table.md").read_text())
    say(f"results: {out / 'results.jsonl'}  figure: {out / 'figure.png'}")


def _prior_map(priors: str | None) -> dict[str, str | None]:
    """`--priors` 'b=c1,c2=none' as {scenario: prior scenario, or None for none}; exits at an
    item that is not SCENARIO=PRIOR of known scenarios."""
    prior_map: dict[str, str | None] = {}
    for item in (priors or "").split(","):
        if not item.strip():
            continue
        if "=" not in item:
            fail(f"--priors: expected SCENARIO=PRIOR, got {item!r}")
        sc_id, prior_id = (x.strip().lower() for x in item.split("=", 1))
        _scenario_run(sc_id, "--priors: ")
        if prior_id != "none":
            _scenario_run(prior_id, "--priors: ")
        prior_map[sc_id] = None if prior_id == "none" else prior_id
    return prior_map


def _run_cells(
    cells: list[Cell],
    budget: float,
    out: Path,
    clock: str,
    as_json: bool,
    *,
    jobs: int,
    queue: bool,
    priors: dict[str, str | None],
) -> None:
    """Before: `out` may hold results of earlier runs of the grid. After: every cell of
    `cells` without a result there (or with an error) has run, locally in `jobs` processes
    or as RQ jobs (`queue`), and appended its row to `out`/results.jsonl; a progress line
    followed the runs on a terminal."""
    from workers.bench.explore import read_results, run_grid

    already = {
        (r["method"], r["scenario"], r["seed"])
        for r in read_results(out / "results.jsonl")
        if r.get("status") != "error"  # run again
    }
    line = ProgressLine(wanted(as_json), "runs", total=len(cells), unit="runs", run="", phase="")
    line.update(completed=sum(1 for c in cells if c.key in already))

    def on_row(row: dict[str, object]) -> None:
        line.update(advance=1, run="", phase="")
        log.info("%s", row)

    def on_cell(cell: Cell) -> Callable[[dict[str, object]], None]:
        line.update(run=f"{cell.method} ({cell.scenario}) seed {cell.seed}", phase="")
        t0 = time.monotonic()

        def on_event(e: dict[str, object]) -> None:
            phase = e.get("phase") or e.get("type")
            it = f" it {e['n']}" if isinstance(e.get("n"), int) else ""
            line.update(phase=f"{phase}{it} {time.monotonic() - t0:.0f}/{budget:.0f} s")

        return on_event

    with line:
        if queue:
            _run_cells_queued(cells, budget, out, clock, on_row)
        else:
            run_grid(
                cells,
                budget,
                out,
                jobs=jobs,
                on_row=on_row,
                on_cell=on_cell,
                priors=priors or None,
                clock=clock,
            )


def _run_cells_queued(
    cells: list[Cell],
    budget: float,
    out: Path,
    clock: str,
    on_row: Callable[[dict[str, object]], None],
) -> None:
    """`cells` run as RQ jobs on the queue of REDIS_URL (for `metaskill worker` processes),
    each row passed to `on_row` as it comes; exits if no Redis is configured."""
    from redis import Redis

    from domains_store.db.queue import make_queue
    from domains_store.settings import Settings
    from workers.bench.explore import run_grid_queued

    settings = Settings()
    try:
        url = settings.resolved_redis_url()
    except RuntimeError as exc:
        fail(str(exc))
    run_grid_queued(
        cells, budget, out, make_queue(settings, Redis.from_url(url)), on_row=on_row, clock=clock
    )
