"""`metaskill export`: a knowledge base as a PDDL domain and problem plain Fast Downward plans
with (multi-typing and learned parameterizations compiled away, as for the `fd-driver`;
with `--strips`, universal effects too)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from metaskill.cli_common import emit, fail, load_knowledge, say


def register(app: typer.Typer, bench_app: typer.Typer) -> None:
    @app.command()
    def export(
        out: Annotated[Path, typer.Option(help="Folder to write domain.pddl and problem.pddl to.")],
        kb_file: Annotated[
            Path | None, typer.Option("--kb", help="Knowledge base JSON (`explore --out`).")
        ] = None,
        version: Annotated[
            int | None, typer.Option(help="Stored version N of --domain instead.", min=1)
        ] = None,
        domain: Annotated[
            str | None, typer.Option(help="Stored domain (default: the scene's name).")
        ] = None,
        data_dir: Annotated[
            Path | None, typer.Option(help="The store of `metaskill serve` (default: ./data).")
        ] = None,
        scenario: Annotated[
            str | None, typer.Option(help="Scenario id: its scene, variant and goal.")
        ] = None,
        scene: Annotated[
            str | None,
            typer.Option(help="Scene (see `metaskill scenes`; default: the knowledge's scene)."),
        ] = None,
        variant: Annotated[str | None, typer.Option(help="Initial-state variant.")] = None,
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
        as_json: Annotated[bool, typer.Option("--json", help="Print JSON.")] = False,
    ) -> None:
        """Write a stored or saved knowledge base, with the initial state observed in its
        scene and a goal, as PDDL files for any planner (no knowledge given: the scene's
        initial knowledge)."""
        from domains_store.defaults import DEFAULT_SCENE
        from domains_store.model import KnowledgeBase
        from domains_store.validation import Invalid, parse_goal
        from scenarios.catalog import FILES_SCENE, UnknownScene
        from scenarios.table import UnknownScenario, get_scenario
        from workers.explore.api import volatile_predicates
        from workers.explore.observation import observe_state
        from workers.planning.base import PlanningTask
        from workers.planning.compile import planner_pddl
        from workers.planning.fast_downward import fast_downward_root
        from workers.worlds import open_scene

        if scenario is not None:
            try:
                sc = get_scenario(scenario)
            except UnknownScenario as exc:
                fail(str(exc.args[0]))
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
        task = PlanningTask.from_kb(kb, init, literals)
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
