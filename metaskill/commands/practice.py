"""`metaskill practice`: a knowledge base's learned actions tried on their sibling goals."""

from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer

from metaskill.cli_common import check_clock, emit, fail, load_knowledge, say
from metaskill.commands import resolve
from metaskill.commands.lifelong import RowLog, curriculum_of
from metaskill.commands.options import CurriculumOpt, JsonReportOpt, ShortClockOpt
from metaskill.progress import ProgressLine, wanted

if TYPE_CHECKING:
    from domains_store.model import KnowledgeBase
    from workers.practice import PracticeReport

app = typer.Typer()
bench_app = typer.Typer()


@bench_app.command("transfer")
def bench_transfer(
    goals: CurriculumOpt = None,
    practice_s: Annotated[
        float, typer.Option("--practice", help="Practice seconds per learned action.", min=0.0)
    ] = 120.0,
    budget: Annotated[float, typer.Option(help="Seconds per curriculum goal.", min=1.0)] = 300.0,
    conjunction_budget: Annotated[
        float, typer.Option(help="Seconds to learn a conjunction planning misses.", min=1.0)
    ] = 60.0,
    seed: Annotated[int, typer.Option(help="Seed of the first goal.")] = 0,
    clock: Annotated[
        str, typer.Option(help="What the budgets count: 'wall', 'cpu' or 'work'.")
    ] = "work",
    separate: Annotated[
        bool,
        typer.Option("--separate", help="Also explore each sibling alone, without practice."),
    ] = False,
    out: Annotated[
        Path | None, typer.Option(help="Write report.json, rows.jsonl, knowledge.json here.")
    ] = None,
    as_json: JsonReportOpt = False,
) -> None:
    """A curriculum, then sibling goals of what it learned (other objects, containers,
    drawers) and conjunctions of two learned goals, each by planning alone before and after
    practice; prints siblings, siblings_by_planning_before/after, conjunctions,
    conjunctions_by_planning, practice_s, versions."""
    from domains_store.serialize import dumps
    from workers.bench.transfer import run_transfer

    check_clock(clock)
    scene, curriculum = curriculum_of(goals, None)
    line = ProgressLine(wanted(as_json), "transfer", None, "goals")

    def show(r: dict[str, object]) -> None:
        line.update(advance=1, last=f"{r.get('stage')} {r.get('goal', '')}")

    with RowLog(out, show) as rows, line:
        report = run_transfer(
            scene,
            curriculum,
            practice_s=practice_s,
            budget_s=budget,
            conjunction_budget_s=conjunction_budget,
            seed=seed,
            clock=clock,
            separate=separate,
            on_row=rows.write,
        )
    kb = report.pop("final_kb")
    if out is not None:
        (out / "knowledge.json").write_text(dumps(kb))
        (out / "report.json").write_text(json.dumps(report, indent=2))
    if as_json:
        emit(report)
        return
    for k in TRANSFER_KEYS:
        say(f"{k:36s} {report[k]}")
    for name, t in report["practice_by_action"].items():
        say(f"  practice {name:28s} {t:8.1f} s")


#: what `bench transfer` prints of its report, in order
TRANSFER_KEYS = (
    "siblings",
    "siblings_by_planning_before",
    "siblings_by_planning_after",
    "conjunctions",
    "conjunctions_by_planning",
    "conjunctions_learned_within_budget",
    "practice_s",
    "separate_s",
    "versions",
)


@app.command("practice")
def practice_cmd(
    kb_file: Annotated[Path, typer.Option("--kb", help="Knowledge base JSON to practise.")],
    budget: Annotated[
        float, typer.Option(help="Seconds for each action's sibling goals.", min=0.01)
    ] = 120.0,
    actions: Annotated[str, typer.Option(help="Comma-separated meta-actions (default: all).")] = "",
    out: Annotated[
        Path | None, typer.Option(help="Write the knowledge after practice (JSON).")
    ] = None,
    method: Annotated[str, typer.Option(help="Method that explores the siblings.")] = "OFL",
    seed: Annotated[int, typer.Option(help="Seed of the first sibling; later ones follow.")] = 0,
    clock: ShortClockOpt = "wall",
    as_json: JsonReportOpt = False,
) -> None:
    """Explore each learned action's sibling goals (its effects with other objects of the
    kinds it was learned with) with the knowledge so far, keeping what verifies; print what
    was practised."""
    from domains_store.defaults import DEFAULT_SCENE
    from domains_store.methods import METHOD_NAMES
    from domains_store.serialize import dumps

    check_clock(clock)
    method = resolve.method(method, METHOD_NAMES)
    kb = load_knowledge(kb_file, None, None, None, DEFAULT_SCENE)
    assert kb is not None
    have = [m.name for m in kb.domain.meta_actions]
    names = resolve.comma_list(actions) or have
    unknown = [a for a in names if a not in have]
    if unknown:
        fail(f"the knowledge has no meta-action {unknown[0]!r}; it has: {', '.join(have)}")
    line = ProgressLine(wanted(as_json), "practice", None, "goals")
    report = _practise(kb, names, budget, method, seed, clock, line)
    if out is not None:
        out.write_text(dumps(report.kb))
    data = report.to_json()
    if as_json:
        emit({**data, **({"out": str(out)} if out is not None else {})})
        return
    for a in data["actions"]:
        say(f"{a['message']} ({a['time_s']:.1f} s)")
        for g in a["skipped"]:
            say(f"  skipped {g}")
    if out is not None:
        say(f"wrote {out}")


def _practise(
    kb: KnowledgeBase,
    names: list[str],
    budget: float,
    method: str,
    seed: int,
    clock: str,
    line: ProgressLine,
) -> PracticeReport:
    """The report of practising meta-actions `names` of `kb` in its scene (`workers.practice`),
    `line` advanced per sibling goal; every world, planner and checker opened here is closed
    again. Exits if `kb` names no scene this installation has."""
    from workers.explore.scene_info import scene_opener
    from workers.explore.verification import WorldPool
    from workers.planning import make_checkers, make_planner
    from workers.practice import practice_world, practise
    from workers.worlds import open_scene

    opener = scene_opener(kb)
    if opener is None:
        fail(f"the knowledge names no scene this installation has ({kb.scene!r})")
    world, skb = open_scene(kb.scene, pictures=False)
    pool = WorldPool(opener)
    planner = make_planner()
    checkers = make_checkers()
    try:
        ready = practice_world(kb, kb.scene, world, skb, pool, planner, checkers)
        with line:
            return practise(
                kb,
                ready.world,
                ready.initial,
                names,
                vocabulary=ready.vocabulary,
                scene_types=ready.scene_types,
                budget_s=budget,
                planner=planner,
                verifier=ready.verifier,
                method=method,
                seed=seed,
                clock=clock,
                scene_kb=ready.scene_kb,
                init=ready.init,
                on_goal=lambda a, g, o: line.update(advance=1, last=f"{a} {g} {o}"),
            )
    finally:
        pool.close()
        planner.close()
        for c in checkers:
            c.close()
        world.close()
