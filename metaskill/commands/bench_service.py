"""`metaskill bench faults` and `metaskill bench api`: the service measured under faults and
under load."""

from __future__ import annotations

from typing import Annotated, Any

import typer

from metaskill.cli_common import emit, fail, say
from metaskill.commands.options import ApiWorkersOpt, ClientsOpt, JsonOpt
from metaskill.progress import ProgressLine, wanted

bench_app = typer.Typer()


@bench_app.command("faults")
def bench_faults(
    clients: ClientsOpt = 50,
    fault: Annotated[
        list[str] | None,
        typer.Option(
            help="Only this fault (repeatable; `baseline`: none, for comparison); "
            "default: all six, in order."
        ),
    ] = None,
    outage_s: Annotated[
        float, typer.Option(help="Seconds PostgreSQL stays stopped.", min=0)
    ] = 30.0,
    warmup_s: Annotated[float, typer.Option(help="Load before each fault (s).", min=0)] = 8.0,
    after_s: Annotated[
        float, typer.Option(help="Load after each fault is over (s).", min=0)
    ] = 10.0,
    drain_s: Annotated[
        float, typer.Option(help="At most this long for a phase's jobs to end (s).", min=1)
    ] = 120.0,
    sqlite: Annotated[
        bool, typer.Option(help="SQLite even when PostgreSQL binaries exist.")
    ] = False,
    as_json: JsonOpt = False,
) -> None:
    """Inject one fault at a time into serve (own PostgreSQL or SQLite, own Redis) under
    load: jobs accepted, lost, duplicated, stuck, recovery seconds, versions written after
    serve stopped, processes left."""
    from metaskill.commands.bench_faults import BASELINE, FAULTS, run_fault_benchmark

    chosen = tuple(fault) if fault else FAULTS
    if not set(chosen) <= {*FAULTS, BASELINE}:
        fail(f"--fault: choose from {', '.join((*FAULTS, BASELINE))}")
    report = run_fault_benchmark(
        clients=clients,
        faults=chosen,
        warmup_s=warmup_s,
        outage_s=outage_s,
        after_s=after_s,
        drain_s=drain_s,
        sqlite=sqlite,
        on_fault=None if as_json else lambda f: say(f"... {f}"),
    )
    if as_json:
        emit(report)
    else:
        _print_faults(report, clients)


def _print_faults(report: dict[str, Any], clients: int) -> None:
    """Before: `report` is `run_fault_benchmark`'s. After: one line per fault and a summary
    line, in columns, are on stdout."""
    say(f"database: {report['database']}, {clients} clients, {report['workers']} workers")
    cols = ("accepted", "lost", "duplicated", "stuck", "recovery_s")
    extra = ("versions_after_stop", "processes_left")
    say(f"{'fault':15s}" + "".join(f"{c:>12s}" for c in cols) + "".join(f"{c:>21s}" for c in extra))

    def cell(v: Any, width: int) -> str:
        return f"{'-' if v is None else v!s:>{width}s}"

    for row in [*report["faults"], {"fault": "summary", **report["summary"]}]:
        rec = row.get("recovery_s", row.get("max_recovery_s"))
        values = [*(row.get(c) for c in cols[:-1]), rec]
        line = f"{row['fault']:15s}" + "".join(cell(v, 12) for v in values)
        line += "".join(cell(row.get(c), 21) for c in extra)
        say(line + (f"  ({row['note']})" if row.get("note") else ""))


@bench_app.command("api")
def bench_api(
    clients: ClientsOpt = 50,
    requests: Annotated[int, typer.Option(help="Requests per endpoint.", min=10)] = 5000,
    versions: Annotated[int, typer.Option(help="Versions of the benchmark domain.")] = 1000,
    api_workers: ApiWorkersOpt = 1,
    only: Annotated[
        list[str] | None,
        typer.Option(
            help="Only this endpoint: post_goals, get_versions or get_domains (repeatable)."
        ),
    ] = None,
    streams: Annotated[
        int,
        typer.Option(
            help="Event streams of a queued job held open while measuring.", min=0, max=20000
        ),
    ] = 0,
    fast_submit: Annotated[
        str | None,
        typer.Option(
            help="The server's METASKILL_FAST_SUBMIT: on, off, or both (a server without, then "
            "one with the throughput pieces; the figures side by side). Default: the "
            "environment's."
        ),
    ] = None,
    as_json: JsonOpt = False,
) -> None:
    """Latency of POST /goals, GET .../versions and GET /domains under concurrent load on
    loopback (with --streams, while that many event streams stay open)."""
    from metaskill.commands.bench_api import ENDPOINTS, run_api_benchmark

    chosen = tuple(only) if only else ENDPOINTS
    if not set(chosen) <= set(ENDPOINTS):
        raise typer.BadParameter(f"--only: choose from {', '.join(ENDPOINTS)}")
    modes = {"on": (True,), "off": (False,), "both": (False, True), None: None}
    if fast_submit not in modes:
        raise typer.BadParameter("--fast-submit: on, off or both")
    # redrawn only as a stage starts: no drawing thread competes with the load generator
    line = ProgressLine(
        wanted(as_json),
        "bench api",
        2 + 2 * len(chosen) + int(streams > 0),
        "stages",
        auto_refresh=False,
        min_interval_s=0.0,
    )
    done = 0

    def on_stage(what: str) -> None:
        nonlocal done
        line.update(description=what, completed=done)
        done += 1

    with line:
        report = run_api_benchmark(
            clients=clients,
            requests=requests,
            versions=versions,
            api_workers=api_workers,
            only=chosen,
            on_stage=on_stage,
            streams=streams,
            fast_submit=modes[fast_submit],
        )
    if as_json:
        emit(report)
    else:
        for k, v in report.items():
            say(f"{k:28s} {v}")
