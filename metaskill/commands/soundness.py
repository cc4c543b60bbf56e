"""`metaskill bench soundness`: plans from every planner with the learned domain, executed."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from metaskill.cli_common import check_clock, emit, fail, say
from metaskill.progress import ProgressLine, wanted


def register(app: typer.Typer, bench_app: typer.Typer) -> None:
    @app.command("certify")
    def certify_cmd(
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
        samples: Annotated[
            int, typer.Option(help="Goals sampled from the knowledge's language.", min=1)
        ] = 12,
        seed: Annotated[int, typer.Option(help="Seed of the sample.")] = 0,
        as_json: Annotated[bool, typer.Option("--json", help="Print the report as JSON.")] = False,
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
        if data["failures"]:
            raise typer.Exit(1)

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
        clock: Annotated[
            str, typer.Option(help="What --budget counts: 'wall', 'cpu' or 'work'.")
        ] = "work",
        timeout: Annotated[float, typer.Option(help="Seconds per planner call.", min=1.0)] = 60.0,
        out: Annotated[
            Path, typer.Option(help="Folder for the knowledge, the PDDL and report.json.")
        ] = Path("runs/soundness"),
        as_json: Annotated[bool, typer.Option("--json", help="Print the report as JSON.")] = False,
    ) -> None:
        """Learn each scenario (or take --kb), export its PDDL as a user would, plan it with
        every planner and execute every plan; print tried/ok per scenario and planner."""
        from domains_store.methods import METHOD_NAMES
        from scenarios.table import UnknownScenario, get_scenario
        from workers.bench.soundness import run_soundness
        from workers.planning.registry import available_planners

        check_clock(clock)
        ids = [s.strip() for s in scenarios.split(",") if s.strip()]
        for sc in ids:
            try:
                get_scenario(sc)
            except UnknownScenario as exc:
                fail(str(exc.args[0]))
        if kb_file is not None and len(ids) != 1:
            fail("--kb is the knowledge of one scenario: give one with --scenarios")
        if kb_file is not None and not kb_file.is_file():
            fail(f"no knowledge base at {kb_file}")
        if method.upper() not in METHOD_NAMES:
            fail(f"unknown method {method!r}; known: {', '.join(METHOD_NAMES)}")
        names = [p.strip() for p in planners.split(",") if p.strip()] or list(available_planners())
        unknown = [p for p in names if p not in available_planners()]
        if unknown:
            fail(f"unknown planner {unknown[0]!r}; known: {', '.join(available_planners())}")
        line = ProgressLine(wanted(as_json), "soundness", len(ids) * len(names), "plans")
        with line:

            def on_try(row: object) -> None:
                line.update(advance=1, last=f"{row.scenario} {row.planner}")  # type: ignore[attr-defined]

            report = run_soundness(
                ids,
                names,
                out,
                kb_file=kb_file,
                method=method.upper(),
                seed=seed,
                budget_s=budget,
                clock=clock,
                timeout_s=timeout,
                on_try=on_try,
            )
        if as_json:
            emit(report)
        else:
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
        if report["failures"]:
            raise typer.Exit(1)
