"""`metaskill bench soundness`: plans from every planner with the learned domain, executed."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any

import typer

from metaskill.cli_common import check_clock, emit, fail, say
from metaskill.commands import resolve
from metaskill.commands.options import (
    JsonReportOpt,
    KbOpt,
    ShortClockOpt,
    StoredDomainOpt,
    StoreOpt,
    VersionOpt,
)
from metaskill.progress import ProgressLine, wanted

app = typer.Typer()
bench_app = typer.Typer()


@app.command("certify")
def certify_cmd(
    kb_file: KbOpt = None,
    version: VersionOpt = None,
    domain: StoredDomainOpt = None,
    data_dir: StoreOpt = None,
    samples: Annotated[
        int, typer.Option(help="Goals sampled from the knowledge's language.", min=1)
    ] = 12,
    seed: Annotated[int, typer.Option(help="Seed of the sample.")] = 0,
    as_json: JsonReportOpt = False,
) -> None:
    """Certify a knowledge base as the service certifies each new version: goals sampled
    from its own language, planned by the robot's planner and the soundness planners,
    every plan executed in its scene; exit 1 if a plan failed."""
    from domains_store.defaults import DEFAULT_SCENE
    from metaskill.cli_common import load_knowledge
    from scenarios.knowledge import scene_kb
    from workers.explore.scene_info import scene_opener, scene_vocabulary, volatile_predicates
    from workers.explore.verification import WorldPool
    from workers.planning import make_checkers, make_planner
    from workers.soundness import certify

    kb = load_knowledge(kb_file, version, domain, data_dir, DEFAULT_SCENE)
    if kb is None:
        fail("give --kb, or --version (with --domain and --data-dir as needed)")
    opener = scene_opener(kb)
    if opener is None:
        fail(f"the knowledge names no scene this installation has ({kb.scene!r})")
    pool = WorldPool(opener)
    planners = [make_planner(), *make_checkers()]
    line = ProgressLine(wanted(as_json), "certify", samples, "goals")
    try:
        with line:
            report = certify(
                kb,
                pool,
                planners,
                volatile_predicates(kb),
                scene_vocabulary(kb),
                frozenset(t.name for t in scene_kb(kb.scene).domain.types),
                samples=samples,
                seed=seed,
                on_goal=lambda a: line.update(advance=1, last=str(a.goal)),
            )
    finally:
        pool.close()
        for p in planners:
            p.close()
    data = report.to_json()
    if as_json:
        emit(data)
    else:
        _print_certificate(data)
    if data["failures"]:
        raise typer.Exit(1)


def _print_certificate(data: dict[str, Any]) -> None:
    """Before: `data` is a certification report's JSON. After: plans and goals per planner,
    each goal's verdict and each failure are on stdout."""
    say(
        f"{data['executed_ok']} of {data['plans']} plans reached their goal; "
        f"{data['planned']} of {data['sampled']} sampled goals planned"
    )
    for name, row in data["by_planner"].items():
        say(f"  {name:16s} planned {row['planned']:3d}  ok {row['executed_ok']:3d}")
    for g in data["goals"]:
        mark = "ok" if g["ok"] else "FAILED"
        say(f"  {g['source']:11s} {g['goal']}: {mark if g['planned'] else 'no plan'}")
    for f in data["failures"]:
        say(f"  FAILED {f['goal']} ({f['planner']}): {f['message']}")


@bench_app.command("soundness")
def bench_soundness(
    scenarios: Annotated[
        str, typer.Option(help="Comma-separated scenario ids (default: all nine).")
    ] = "a,b,c1,c2,c3,c4,d1,d2,e",
    planners: Annotated[
        str,
        typer.Option(
            help="Comma-separated planners (default: every `metaskill planners` entry; "
            "fd-driver is the driver's lama-first, fd-driver-opt its seq-opt-lmcut)."
        ),
    ] = "",
    kb_file: Annotated[
        Path | None,
        typer.Option("--kb", help="Knowledge base JSON to test instead of learning it."),
    ] = None,
    method: Annotated[str, typer.Option(help="Method that learns each scenario.")] = "OFL",
    seed: Annotated[int, typer.Option(help="Seed of the learning runs.")] = 0,
    budget: Annotated[float, typer.Option(help="Seconds per learning run.", min=1.0)] = 120.0,
    clock: ShortClockOpt = "work",
    timeout: Annotated[float, typer.Option(help="Seconds per planner call.", min=1.0)] = 60.0,
    out: Annotated[
        Path, typer.Option(help="Folder for the knowledge, the PDDL and report.json.")
    ] = Path("runs/soundness"),
    as_json: JsonReportOpt = False,
) -> None:
    """Learn each scenario (or take --kb), export its PDDL as a user would, plan it with
    every planner and execute every plan; print tried/ok per scenario and planner."""
    from domains_store.methods import METHOD_NAMES
    from workers.bench.soundness import run_soundness

    check_clock(clock)
    ids = resolve.comma_list(scenarios)
    resolve.scenarios(ids)
    if kb_file is not None and len(ids) != 1:
        fail("--kb is the knowledge of one scenario: give one with --scenarios")
    if kb_file is not None and not kb_file.is_file():
        fail(f"no knowledge base at {kb_file}")
    method = resolve.method(method, METHOD_NAMES)
    names = _planner_names(planners)
    line = ProgressLine(wanted(as_json), "soundness", len(ids) * len(names), "plans")
    with line:

        def on_try(row: object) -> None:
            line.update(advance=1, last=f"{row.scenario} {row.planner}")  # type: ignore[attr-defined]

        report = run_soundness(
            ids,
            names,
            out,
            kb_file=kb_file,
            method=method,
            seed=seed,
            budget_s=budget,
            clock=clock,
            timeout_s=timeout,
            on_try=on_try,
        )
    if as_json:
        emit(report)
    else:
        _print_soundness(report, ids, names, out)
    if report["failures"]:
        raise typer.Exit(1)


def _planner_names(planners: str) -> list[str]:
    """The planners of a comma-separated `--planners` (empty: every available one); exits at
    the first unknown name."""
    from workers.planning.registry import available_planners

    names = resolve.comma_list(planners) or list(available_planners())
    unknown = [p for p in names if p not in available_planners()]
    if unknown:
        fail(f"unknown planner {unknown[0]!r}; known: {', '.join(available_planners())}")
    return names


def _print_soundness(report: dict[str, Any], ids: list[str], names: list[str], out: Path) -> None:
    """Before: `report` is `run_soundness`'s over scenarios `ids` and planners `names`. After:
    a table of ok/tried per scenario and planner, the totals and each failure are on stdout."""
    width = max(len(p) for p in names)
    say(f"{'scenario':9s}  " + "  ".join(f"{p:>{width}s}" for p in names))
    for sc in ids:
        cells = report["by_scenario"].get(sc)
        if cells is None:
            say(f"{sc:9s}  not learned")
            continue
        row = []
        for p in names:
            c = cells.get(p, {"tried": 0, "ok": 0})
            row.append(f"{c['ok']}/{c['tried']}".rjust(width))
        say(f"{sc:9s}  " + "  ".join(row))
    say(
        f"{report['executed_ok']} of {report['plans']} plans executed and reached the "
        f"goal; {len(report['no_plan'])} planner calls found no plan"
    )
    for f in report["failures"]:
        say(f"  FAILED {f['scenario']} {f['planner']}: {f['message']}")
    say(f"report: {out / 'report.json'}")
