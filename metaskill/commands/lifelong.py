"""`metaskill bench lifelong`: one knowledge base carried through a curriculum of goals."""

from __future__ import annotations

import json
import sys
from collections.abc import Callable
from functools import partial
from pathlib import Path
from typing import IO, TYPE_CHECKING, Annotated, Any

import typer

from domains_store.defaults import DEFAULT_CLOCK
from domains_store.methods import DEFAULT_METHOD, METHODS, method_choices
from metaskill.cli_common import check_clock, emit, fail, read_text, say
from metaskill.commands.options import CurriculumOpt, JsonReportOpt

if TYPE_CHECKING:
    from domains_store.model import KnowledgeBase

#: the methods a curriculum runs with: those that explore without a demonstration
LIFELONG_METHODS = tuple(
    name for name, spec in METHODS.items() if spec.explores and not spec.use_demonstration
)


bench_app = typer.Typer()


@bench_app.command("lifelong")
def bench_lifelong(
    goals: CurriculumOpt = None,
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
        typer.Option("--separate", help="Also explore each goal alone from the initial knowledge."),
    ] = False,
    out: Annotated[
        Path | None,
        typer.Option(help="Write rows.jsonl, report.json, table.md, figure.png here."),
    ] = None,
    as_json: JsonReportOpt = False,
) -> None:
    """Carry one knowledge base through a curriculum; report learning and retention."""
    from workers.bench.lifelong import markdown_table, run_lifelong, write_outputs

    if method.upper() not in LIFELONG_METHODS:
        fail(f"unknown method {method!r}: use one of {', '.join(LIFELONG_METHODS)}")
    check_clock(clock)
    if scene is not None and goals is None:
        fail("--scene needs --goals (the scenario table is for its own scene)")
    scene, curriculum = curriculum_of(goals, scene)
    progress = _progress(len(curriculum) * (passes + 1), not as_json and sys.stderr.isatty())
    show_row, on_event, bar = progress
    try:
        if bar is not None:
            bar.start()
        with RowLog(out, show_row) as rows:
            report = run_lifelong(
                scene,
                curriculum,
                passes=passes,
                method=method.upper(),
                budget_s=budget,
                seed=seed,
                separate=separate,
                clock=clock,
                on_row=rows.write,
                on_event=on_event,
                on_knowledge=partial(_save_knowledge, out),
            )
    finally:
        if bar is not None:
            bar.stop()
    if out is not None:
        write_outputs(report, out)
    report.pop("final_kb", None)
    if as_json:
        emit(report)
    else:
        say(markdown_table(report))
        if out is not None:
            say(f"outputs in {out}")


def curriculum_of(goals: Path | None, scene: str | None) -> tuple[str, list[Any]]:
    """(scene, curriculum): the goals of the curriculum file `goals` in `scene` (None: the
    scenario table's scene), or with no file the scenario table in table order; exits if the
    scene is unknown or the file is not a curriculum."""
    from scenarios.catalog import UnknownScene
    from scenarios.knowledge import scene_variants
    from workers.bench.lifelong import CurriculumError, read_curriculum, table_curriculum
    from workers.worlds import open_scene

    table_scene, curriculum = table_curriculum()
    name = scene or table_scene
    if goals is None:
        return name, list(curriculum)
    text = read_text(goals, "curriculum")

    def kb_for(variant: str) -> KnowledgeBase:
        world, kb = open_scene(name, variant or None, pictures=False)
        world.close()
        return kb

    try:
        variants = scene_variants(name)
        return name, list(read_curriculum(text, kb_for, variants))
    except UnknownScene as exc:
        fail(str(exc.args[0]))
    except CurriculumError as exc:
        fail(f"{goals}: {exc}")


class RowLog:
    """Rows as a run reports them: each appended to `out`/rows.jsonl (if `out` is given, which
    then exists) as soon as it comes, so a long run can be followed, and passed to `show`."""

    def __init__(self, out: Path | None, show: Callable[[dict[str, Any]], None] | None) -> None:
        self._show = show
        self._file: IO[str] | None = None
        if out is not None:
            out.mkdir(parents=True, exist_ok=True)
            self._file = (out / "rows.jsonl").open("w")

    def write(self, row: dict[str, Any]) -> None:
        """Append `row` (flushed) and show it."""
        if self._file is not None:
            self._file.write(json.dumps(row) + "\n")
            self._file.flush()
        if self._show is not None:
            self._show(row)

    def __enter__(self) -> RowLog:
        return self

    def __exit__(self, *_exc: object) -> None:
        if self._file is not None:
            self._file.close()


def _save_knowledge(out: Path | None, index: int, kb: KnowledgeBase) -> None:
    """What goal `index` started from, to replay it alone (`metaskill explore --prior`), in
    `out`/knowledge/ (nothing without `out`)."""
    if out is not None:
        from domains_store.serialize import dumps

        (out / "knowledge").mkdir(exist_ok=True)
        (out / "knowledge" / f"before-{index:03d}.json").write_text(dumps(kb))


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
