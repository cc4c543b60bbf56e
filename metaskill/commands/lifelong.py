"""`metaskill bench lifelong`: one knowledge base carried through a curriculum of goals."""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Annotated, Any

import typer

from domains_store.defaults import DEFAULT_CLOCK
from domains_store.methods import DEFAULT_METHOD, METHODS, method_choices
from metaskill.cli_common import check_clock, emit, fail, read_text, say

#: the methods a curriculum runs with: those that explore without a demonstration
LIFELONG_METHODS = tuple(
    name for name, spec in METHODS.items() if spec.explores and not spec.use_demonstration
)


def register(app: typer.Typer, bench_app: typer.Typer) -> None:
    @bench_app.command("lifelong")
    def bench_lifelong(
        goals: Annotated[
            Path | None,
            typer.Option(
                help="Curriculum file: a scenario id or goal literals [variant=NAME] [l_max=N] "
                "per line (default: the scenario table in table order)."
            ),
        ] = None,
        scene: Annotated[
            str | None,
            typer.Option(help="Scene of the curriculum file (default: the scenario table's)."),
        ] = None,
        passes: Annotated[
            int, typer.Option(help="Shuffled passes after the first.", min=0, max=20)
        ] = 3,
        method: Annotated[str, typer.Option(help=f"{method_choices(LIFELONG_METHODS)}.")] = (
            DEFAULT_METHOD
        ),
        budget: Annotated[float, typer.Option(help="Seconds per goal.", min=1.0)] = 300.0,
        seed: Annotated[int, typer.Option(help="Seed of the first goal; later ones follow.")] = 0,
        clock: Annotated[
            str,
            typer.Option(
                help="What --budget and the goals' times count: 'wall' seconds, 'cpu' "
                "seconds of the runs and their planner, or 'work' (counted work in reference "
                "CPU seconds: the same result on any machine)."
            ),
        ] = DEFAULT_CLOCK,
        separate: Annotated[
            bool,
            typer.Option(
                "--separate", help="Also explore each goal alone from the initial knowledge."
            ),
        ] = False,
        out: Annotated[
            Path | None,
            typer.Option(help="Write rows.jsonl, report.json, table.md, figure.png here."),
        ] = None,
        as_json: Annotated[bool, typer.Option("--json", help="Print the report as JSON.")] = False,
    ) -> None:
        """Carry one knowledge base through a curriculum; report learning and retention."""
        from domains_store.model import KnowledgeBase
        from workers.bench.lifelong import (
            CurriculumError,
            markdown_table,
            read_curriculum,
            run_lifelong,
            table_curriculum,
            write_outputs,
        )

        if method.upper() not in LIFELONG_METHODS:
            fail(f"unknown method {method!r}: use one of {', '.join(LIFELONG_METHODS)}")
        check_clock(clock)
        table_scene, curriculum = table_curriculum()
        if scene is not None and goals is None:
            fail("--scene needs --goals (the scenario table is for its own scene)")
        scene = scene or table_scene
        if goals is not None:
            from scenarios.catalog import UnknownScene
            from scenarios.knowledge import scene_variants
            from workers.worlds import open_scene

            text = read_text(goals, "curriculum")
            name = scene

            def kb_for(variant: str) -> KnowledgeBase:
                world, kb = open_scene(name, variant or None, pictures=False)
                world.close()
                return kb

            try:
                variants = scene_variants(scene)
                curriculum = read_curriculum(text, kb_for, variants)
            except UnknownScene as exc:
                fail(str(exc.args[0]))
            except CurriculumError as exc:
                fail(f"{goals}: {exc}")
        progress = _progress(len(curriculum) * (passes + 1), not as_json and sys.stderr.isatty())
        show_row, on_event, bar = progress
        live = None
        if out is not None:
            out.mkdir(parents=True, exist_ok=True)
            live = (out / "rows.jsonl").open("w")

        def on_row(row: dict[str, Any]) -> None:
            # each goal's row as soon as it is done, so a long run can be followed
            if live is not None:
                live.write(json.dumps(row) + "\n")
                live.flush()
            if show_row is not None:
                show_row(row)

        def on_knowledge(index: int, kb: KnowledgeBase) -> None:
            # what each goal started from, to replay it alone (metaskill explore --prior)
            if out is not None:
                from domains_store.serialize import dumps

                (out / "knowledge").mkdir(exist_ok=True)
                (out / "knowledge" / f"before-{index:03d}.json").write_text(dumps(kb))

        try:
            if bar is not None:
                bar.start()
            report = run_lifelong(
                scene,
                curriculum,
                passes=passes,
                method=method.upper(),
                budget_s=budget,
                seed=seed,
                separate=separate,
                clock=clock,
                on_row=on_row,
                on_event=on_event,
                on_knowledge=on_knowledge,
            )
        finally:
            if bar is not None:
                bar.stop()
            if live is not None:
                live.close()
        if out is not None:
            write_outputs(report, out)
        report.pop("final_kb", None)
        if as_json:
            emit(report)
        else:
            say(markdown_table(report))
            if out is not None:
                say(f"outputs in {out}")


def _progress(total: int, enabled: bool) -> tuple[Any, Any, Any]:
    """(on_row, on_event, bar): a live line of goals done, the current goal and its phase."""
    if not enabled:
        return None, None, None
    from rich.console import Console
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

    bar = Progress(
        TextColumn("[bold]goals"),
        BarColumn(),
        TextColumn("{task.completed}/{task.total}"),
        TextColumn("{task.fields[now]}"),
        TimeElapsedColumn(),
        console=Console(stderr=True),
        transient=True,
    )
    task = bar.add_task("lifelong", total=total, now="")

    def on_row(row: dict[str, Any]) -> None:
        bar.update(task, advance=1, now=f"last: {row['label']} {row['status']}")

    def on_event(event: dict[str, object]) -> None:
        phase = event.get("phase")
        if isinstance(phase, str):
            bar.update(task, now=f"phase {phase}")

    return on_row, on_event, bar
