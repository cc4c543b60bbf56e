"""`metaskill export`: a knowledge base as a PDDL domain and problem plain Fast Downward plans
with (multi-typing and learned parameterizations compiled away, as for the `fd-driver`;
with `--strips`, universal effects too)."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer

from metaskill.cli_common import emit, fail, load_knowledge, say
from metaskill.commands import resolve
from metaskill.commands.options import (
    JsonOpt,
    KbOpt,
    ScenarioOpt,
    StoredDomainOpt,
    StoreOpt,
    VariantOpt,
    VersionOpt,
)

if TYPE_CHECKING:
    from domains_store.model import KnowledgeBase
    from workers.planning.base import PlanningTask

app = typer.Typer()


@app.command()
def export(
    out: Annotated[Path, typer.Option(help="Folder to write domain.pddl and problem.pddl to.")],
    kb_file: KbOpt = None,
    version: VersionOpt = None,
    domain: StoredDomainOpt = None,
    data_dir: StoreOpt = None,
    scenario: ScenarioOpt = None,
    scene: Annotated[
        str | None,
        typer.Option(help="Scene (see `metaskill scenes`; default: the knowledge's scene)."),
    ] = None,
    variant: VariantOpt = None,
    goal: Annotated[
        str | None, typer.Option(help='Goal literals (default: the scenario\'s), "(...)".')
    ] = None,
    strips: Annotated[
        bool,
        typer.Option(
            "--strips",
            help="Without universal effects, for planners that read none: each forall "
            "delete becomes one delete per object (the objects become domain constants).",
        ),
    ] = False,
    as_json: JsonOpt = False,
) -> None:
    """Write a stored or saved knowledge base, with the initial state observed in its
    scene and a goal, as PDDL files for any planner (no knowledge given: the scene's
    initial knowledge)."""
    from domains_store.defaults import DEFAULT_SCENE
    from scenarios.catalog import FILES_SCENE
    from workers.planning.compile import planner_pddl
    from workers.planning.fast_downward import fast_downward_root

    if scenario is not None:
        sc = resolve.scenario(scenario)
        scene = scene or sc.scene
        variant = variant if variant is not None else sc.variant
        goal = goal or sc.goal
    learned: KnowledgeBase | None = load_knowledge(
        kb_file, version, domain, data_dir, scene or DEFAULT_SCENE
    )
    scene = scene or (learned.scene if learned is not None else None)
    if not scene or scene == FILES_SCENE:
        fail("give --scene or --scenario (the knowledge names no scene)")
    if learned is not None and learned.scene not in (scene, FILES_SCENE):
        fail(f"the knowledge is of scene {learned.scene!r}, not {scene!r}")
    if goal is None:
        fail("give --goal or --scenario")
    task, left_out = _observed_task(learned, scene, variant, goal)
    domain_text, problem_text = planner_pddl(task, strips=strips)
    source = (
        str(kb_file)
        if kb_file is not None
        else f"version {version} of {domain or scene}"
        if version is not None
        else f"the initial knowledge of {scene}"
    )
    header = f"; exported by metaskill from {source}\n"
    where = f"scene {scene}" + (f", variant {variant}" if variant else "")
    note = f"; initial state observed in {where}"
    if left_out:
        note += f" (without {', '.join(left_out)}, which the robot does not plan with)"
    out.mkdir(parents=True, exist_ok=True)
    domain_path, problem_path = out / "domain.pddl", out / "problem.pddl"
    domain_path.write_text(header + domain_text)
    problem_path.write_text(header + note + "\n" + problem_text)
    driver = fast_downward_root() / "fast-downward.py"
    command = f"python {driver} --alias lama-first {domain_path} {problem_path}"
    if as_json:
        emit({"domain": str(domain_path), "problem": str(problem_path), "plan_with": command})
    else:
        say(f"wrote {domain_path} and {problem_path}")
        say(f"plan with: {command}")


def _observed_task(
    learned: KnowledgeBase | None, scene: str, variant: str | None, goal: str
) -> tuple[PlanningTask, tuple[str, ...]]:
    """The planning task of `goal` with the `learned` knowledge (None: the scene's initial
    knowledge) from the initial state observed in `scene`'s `variant`, and the volatile
    predicates the observation left out; the scene's world is closed again. Exits if the
    scene, the variant or the goal is unknown."""
    from domains_store.validation import Invalid, parse_goal
    from scenarios.catalog import UnknownScene
    from workers.explore.api import volatile_predicates
    from workers.explore.observation import observe_state
    from workers.planning.base import PlanningTask
    from workers.worlds import open_scene

    try:
        world, scene_kb = open_scene(scene, variant, pictures=False)
    except UnknownScene as exc:
        fail(str(exc.args[0]))
    except KeyError as exc:  # an unknown variant
        fail(str(exc.args[0]))
    try:
        kb = scene_kb
        if learned is not None:  # another variant may have other objects
            kb = learned.on_scene_objects(scene_kb) if variant else learned
        try:
            literals = parse_goal(goal, kb)
        except Invalid as exc:
            fail(str(exc))
        left_out = volatile_predicates(kb)
        names = [o for o, _ in kb.all_objects()]
        init = observe_state(world, kb, names, left_out)
    finally:
        world.close()
    return PlanningTask.from_kb(kb, init, literals), left_out
