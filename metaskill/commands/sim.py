"""CLI commands of the simulation: scene pictures, oracle runs, plan execution, benchmark."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated, Any, NoReturn

import typer


def _cli() -> Any:
    """The CLI's helpers (imported late: the CLI module imports this one)."""
    from metaskill import cli_common as cli

    return cli


def emit(data: object) -> None:
    _cli().emit(data)


def say(text: str) -> None:
    _cli().say(text)


def fail(message: str) -> NoReturn:
    _cli().fail(message)
    raise AssertionError("unreachable: fail exits")


def read_text(path: Path, what: str) -> str:
    return str(_cli().read_text(path, what))


def _scenario(scenario_id: str) -> Any:
    from scenarios.table import UnknownScenario, get_scenario

    try:
        return get_scenario(scenario_id)
    except UnknownScenario as exc:
        fail(str(exc.args[0]))


def _read_sim_plan(
    path: Path,
) -> tuple[list[tuple[str, ...]], list[dict[str, Any] | None], dict[str, Any]]:
    """A plan file: `(action arg ...)` lines; or JSON: a list of steps, each a list of words
    or {"step": [...], "continuous": {...}}; or {"positions": {name: [x, y, z]}, "steps": [...]}."""
    read_plan = _cli().read_plan
    text = read_text(path, "plan").strip()
    if not text.startswith(("[", "{")):
        lines: list[tuple[str, ...]] = read_plan(path)
        return lines, [None] * len(lines), {}
    try:
        data = json.loads(text)
    except ValueError as exc:
        fail(f"{path}: not JSON ({exc})")
    positions: dict[str, Any] = {}
    if isinstance(data, dict):
        positions = dict(data.get("positions", {}))
        data = data.get("steps", [])
    if not isinstance(data, list):
        fail(f"{path}: expected a list of steps")
    steps: list[tuple[str, ...]] = []
    conts: list[dict[str, Any] | None] = []
    for n, item in enumerate(data, 1):
        if isinstance(item, dict):
            words, cont = item.get("step"), item.get("continuous")
        else:
            words, cont = item, None
        if not isinstance(words, list) or not words:
            fail(f"{path}: step {n} is not a list of words")
        steps.append(tuple(str(w).lower() for w in words))
        conts.append(
            {k: tuple(v) if isinstance(v, list) else v for k, v in cont.items()} if cont else None
        )
    return steps, conts, positions


def _with_learned(learned: Any, scene_kb: Any, variant: str | None) -> Any:
    """The learned knowledge (over the objects of the scenario's variant), knowing the
    scenario's positions too."""
    kb = learned.on_scene_objects(scene_kb) if variant else learned
    for p in scene_kb.positions:
        if p.name not in kb.position_index:
            kb = kb.with_position(p)
    return kb


def register(app: typer.Typer, bench_app: typer.Typer) -> None:
    @app.command("scene")
    def scene_cmd(
        scenario: Annotated[str, typer.Option(help="Scenario id (its scene and variant).")],
        out: Annotated[Path, typer.Option(help="PNG file to write.")] = Path("scene.png"),
        goal_state: Annotated[
            bool, typer.Option("--goal-state", help="Run the oracle first, render its end state.")
        ] = False,
        width: Annotated[int, typer.Option(min=64, max=4096)] = 800,
        height: Annotated[int, typer.Option(min=64, max=4096)] = 600,
    ) -> None:
        """Render a scenario's initial (or oracle end) state from the fixed camera."""
        from workers.sim.oracle import open_for, run_plan

        sc = _scenario(scenario)
        world, kb = open_for(sc)
        try:
            if goal_state:
                conts = [dict(s.continuous) or None for s in sc.oracle]
                run_plan(world, kb, sc.plan(), sc.goal_literals(), conts)
            world.snapshot_png(out, width, height)
        finally:
            world.close()
        say(f"wrote {out}")

    @app.command("oracle")
    def oracle_cmd(
        scenario: Annotated[str, typer.Option(help="Scenario id (a, b, c1..c4, d1, d2, e).")],
        as_json: Annotated[bool, typer.Option("--json", help="Print JSON.")] = False,
        snapshot: Annotated[Path | None, typer.Option(help="Write a PNG of the end state.")] = None,
    ) -> None:
        """Execute a scenario's oracle sequence with verification."""
        from workers.sim.oracle import run_oracle

        _scenario(scenario)
        result = run_oracle(scenario, snapshot)
        summary = {k: result[k] for k in ("success", "steps", "sim_time_s", "wall_s")}
        failed = result["execution"]["failed_step"]  # type: ignore[index]
        if as_json:
            emit(summary | {"scenario": scenario, "failed_step": failed})
        else:
            reached = "goal reached" if result["success"] else "goal NOT reached"
            say(f"oracle ({scenario}): {summary['steps']} steps, {reached}")
            if failed:
                say(
                    f"failed at step {failed['index'] + 1} ({' '.join(failed['step'])}): "
                    f"{failed['reason']}"
                )
            say(f"simulated {summary['sim_time_s']} s in {summary['wall_s']} s")
            if snapshot is not None:
                say(f"wrote {snapshot}")
        if not result["success"]:
            raise typer.Exit(1)

    @app.command("execute")
    def execute_cmd(
        scenario: Annotated[
            str, typer.Option(help="Scenario id: scene, variant, goal, positions.")
        ],
        plan_file: Annotated[Path, typer.Option("--plan", help="Plan file.")],
        kb_file: Annotated[
            Path | None,
            typer.Option(
                "--kb", help="Learned knowledge (`explore --out`): its actions and positions."
            ),
        ] = None,
        version: Annotated[
            int | None, typer.Option(help="Use stored version N of --domain instead.", min=1)
        ] = None,
        domain: Annotated[
            str | None, typer.Option(help="Stored domain (default: the scenario's scene).")
        ] = None,
        data_dir: Annotated[
            Path | None, typer.Option(help="The store of `metaskill serve` (default: ./data).")
        ] = None,
        as_json: Annotated[bool, typer.Option("--json", help="Print JSON.")] = False,
    ) -> None:
        """Execute a plan in the simulation with verification of every effect (learned
        meta-actions expand into their skills; learned positions come from --kb/--version)."""
        from domains_store.model import Position
        from workers.sim.oracle import open_for, run_plan

        sc = _scenario(scenario)
        from scenarios.table import load_table

        learned = _cli().load_knowledge(kb_file, version, domain, data_dir, load_table().scene)
        steps, conts, positions = _read_sim_plan(plan_file)
        world, kb = open_for(sc)
        if learned is not None:
            kb = _with_learned(learned, kb, sc.variant)
            for p in kb.positions:
                world.add_position(p)
        try:
            for name, xyz in sorted(positions.items()):
                try:
                    p = Position(str(name), (float(xyz[0]), float(xyz[1]), float(xyz[2])))
                except (ValueError, TypeError, IndexError) as exc:
                    fail(f"bad position {name}: {exc}")
                kb = kb.with_position(p)
                world.add_position(p)
            report, summary = run_plan(world, kb, steps, sc.goal_literals(), conts)
        finally:
            world.close()
        # the report's verdict: every step ran *and* the goal holds at the end
        out = summary | report.to_json()
        if as_json:
            emit(out)
        else:
            f = report.failed
            if f is None:
                reached = "reached" if report.goal_reached else "NOT reached"
                say(f"all {len(steps)} steps executed; goal {reached}")
            else:
                say(f"step {f.index + 1} ({' '.join(f.step)}) failed: {f.reason}")
            say(f"simulated {summary['sim_time_s']} s in {summary['wall_s']} s")
        if not out["success"]:
            raise typer.Exit(1)

    @bench_app.command("sim")
    def bench_sim(
        repeats: Annotated[
            int, typer.Option(help="Repetitions of builds and oracle runs.", min=1)
        ] = 3,
        as_json: Annotated[bool, typer.Option("--json", help="Print JSON.")] = False,
    ) -> None:
        """Scene build time, restoreState time, (c1) oracle wall time, skill speed."""
        from workers.sim.bench import run_sim_benchmark

        report = run_sim_benchmark(repeats)
        if as_json:
            emit(report)
            return
        for k, v in report.items():
            if k != "skills":
                say(f"{k:26s} {v}")
        say("skill           calls  sim s/call  wall s/call  sim s per wall s")
        for name, row in report["skills"].items():  # type: ignore[attr-defined]
            say(
                f"{name:15s} {row['calls']:5d}  {row['sim_s_per_call']:10.3f}  "
                f"{row['wall_s_per_call']:11.4f}  {row['sim_s_per_wall_s']:16.1f}"
            )
