"""CLI commands of the simulation: scene pictures, oracle runs, plan execution, benchmark."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated, Any

import typer

from metaskill import cli_common
from metaskill.cli_common import emit, fail, read_text, say
from metaskill.commands import resolve
from metaskill.commands.options import (
    JsonOpt,
    ScenarioOpt,
    StoredDomainOpt,
    StoreOpt,
    VariantOpt,
    VersionOpt,
)


def _read_sim_plan(
    path: Path,
) -> tuple[list[tuple[str, ...]], list[dict[str, Any] | None], dict[str, Any]]:
    """A plan file: `(action arg ...)` lines; or JSON: a list of steps, each a list of words
    or {"step": [...], "continuous": {...}}; or {"positions": {name: [x, y, z]}, "steps": [...]}."""
    text = read_text(path, "plan").strip()
    if not text.startswith(("[", "{")):
        lines = cli_common.read_plan(path)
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


def _oracle_ids(scenario: str | None, scene: str | None) -> list[str]:
    """The scenarios whose oracles `metaskill oracle` runs."""
    if (scenario is None) == (scene is None):
        fail("give --scenario or --scene (one of them)")
    if scenario is not None:
        return [resolve.scenario(scenario).id]
    assert scene is not None
    return resolve.table_ids(
        scene, "scene {scene} has no scenario table (a scenarios.yaml in its bundle)"
    )


def _open_world(sc: Any, scene: str, variant: str | None) -> tuple[Any, Any]:
    """The world of scenario `sc` (its variant, unless `variant` is given), or of `scene`."""
    from workers.sim.oracle import open_for

    if sc is not None and variant is None:
        return open_for(sc)
    world, kb = resolve.simulated_scene(
        scene, variant, "scene {scene} is physics-free: run plans there with `metaskill simulate`"
    )
    for p in sc.position_objects() if sc is not None else ():
        kb = kb.with_position(p)
        world.add_position(p)
    return world, kb


app = typer.Typer()
bench_app = typer.Typer()


@app.command("oracle")
def oracle_cmd(
    scenario: ScenarioOpt = None,
    scene: Annotated[
        str | None, typer.Option(help="Every scenario of this scene's table instead.")
    ] = None,
    as_json: JsonOpt = False,
    snapshot: Annotated[
        Path | None, typer.Option(help="Write a PNG of the end state (one scenario).")
    ] = None,
) -> None:
    """Execute a scenario's oracle sequence (or each of a scene's) with verification;
    exit 1 if one does not reach its goal."""
    from workers.sim.oracle import run_oracle

    ids = _oracle_ids(scenario, scene)
    if snapshot is not None and len(ids) != 1:
        fail("--snapshot needs one scenario (--scenario)")
    results = []
    for sid in ids:
        result = run_oracle(sid, snapshot)
        summary = {k: result[k] for k in ("success", "steps", "sim_time_s", "wall_s", "work_s")}
        failed = result["execution"]["failed_step"]  # type: ignore[index]
        results.append(summary | {"scenario": sid, "failed_step": failed})
        if as_json:
            continue
        reached = "goal reached" if result["success"] else "goal NOT reached"
        say(f"oracle ({sid}): {summary['steps']} steps, {reached}")
        if failed:
            say(
                f"failed at step {failed['index'] + 1} ({' '.join(failed['step'])}): "
                f"{failed['reason']}"
            )
        say(
            f"simulated {summary['sim_time_s']} s in {summary['wall_s']} s"
            f" ({summary['work_s']} work-s)"
        )
        if snapshot is not None:
            say(f"wrote {snapshot}")
    if as_json:
        emit(results[0] if scenario is not None else {"scene": scene, "oracles": results})
    if not all(r["success"] for r in results):
        raise typer.Exit(1)


@app.command("execute")
def execute_cmd(
    plan_file: Annotated[Path, typer.Option("--plan", help="Plan file.")],
    scenario: ScenarioOpt = None,
    scene: Annotated[
        str | None, typer.Option(help="A simulated scene instead of a scenario.")
    ] = None,
    variant: VariantOpt = None,
    goal: Annotated[
        str | None, typer.Option(help="The goal to check at the end (default: the scenario's).")
    ] = None,
    kb_file: Annotated[
        Path | None,
        typer.Option(
            "--kb", help="Learned knowledge (`explore --out`): its actions and positions."
        ),
    ] = None,
    version: VersionOpt = None,
    domain: StoredDomainOpt = None,
    data_dir: StoreOpt = None,
    as_json: JsonOpt = False,
) -> None:
    """Execute a plan in the simulation with verification of every effect (learned
    meta-actions expand into their skills; learned positions come from --kb/--version).
    A plan whose steps all run but whose goal does not hold fails too (exit 1)."""
    if (scenario is None) == (scene is None):
        fail("give --scenario or --scene (one of them)")
    sc = resolve.scenario(scenario) if scenario is not None else None
    scene_name = sc.scene if sc is not None else scene
    assert scene_name is not None
    learned = cli_common.load_knowledge(kb_file, version, domain, data_dir, scene_name)
    steps, conts, positions = _read_sim_plan(plan_file)
    world, kb = _open_world(sc, scene_name, variant)
    the_variant = variant if variant is not None else (sc.variant if sc else None)
    if learned is not None:
        kb = _with_learned(learned, kb, the_variant)
        for p in kb.positions:
            world.add_position(p)
    goal_text = goal if goal is not None else (sc.goal if sc is not None else None)
    try:
        report, summary = _execute(world, kb, steps, conts, positions, goal_text)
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


def _execute(
    world: Any,
    kb: Any,
    steps: list[tuple[str, ...]],
    conts: list[dict[str, Any] | None],
    positions: dict[str, Any],
    goal_text: str | None,
) -> tuple[Any, dict[str, Any]]:
    """Before: `world` is open in its initial state. After: the plan file's `positions` are
    known to `world` and `kb`, `steps` ran in `world` with verification, and the run's report
    and summary are returned (`run_plan`'s); exits on a bad position or goal."""
    from domains_store.model import Position
    from domains_store.validation import Invalid, parse_goal
    from workers.sim.oracle import run_plan

    for name, xyz in sorted(positions.items()):
        try:
            p = Position(str(name), (float(xyz[0]), float(xyz[1]), float(xyz[2])))
        except (ValueError, TypeError, IndexError) as exc:
            fail(f"bad position {name}: {exc}")
        kb = kb.with_position(p)
        world.add_position(p)
    if goal_text is None:
        fail("give --goal: a scene has no goal of its own")
    try:
        literals = parse_goal(goal_text, kb)
    except Invalid as exc:
        fail(str(exc))
    result: tuple[Any, dict[str, Any]] = run_plan(world, kb, steps, literals, conts)
    return result


@bench_app.command("sim")
def bench_sim(
    repeats: Annotated[int, typer.Option(help="Repetitions of builds and oracle runs.", min=1)] = 3,
    as_json: JsonOpt = False,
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
