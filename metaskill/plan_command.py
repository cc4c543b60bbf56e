"""`metaskill plan`: read a PDDL domain and problem, plan, print the plan.

The console script runs this without loading the CLI framework when the arguments are plain
(Typer and its imports cost more start-up than planning a small task); `--help` and malformed
arguments go through the full CLI, which gives the usual help and errors.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from domains_store.defaults import DEFAULT_PLANNER

DEFAULT_TIMEOUT_S = 60.0


class _Usage(Exception):
    """The arguments need the full CLI (help, or an error to report its way)."""


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # type: ignore[override]
        raise _Usage(message)


def _parser() -> _Parser:
    p = _Parser(prog="metaskill plan", add_help=False)
    p.add_argument("--domain", type=Path, required=True)
    p.add_argument("--problem", type=Path, required=True)
    p.add_argument("--planner", default=DEFAULT_PLANNER)
    p.add_argument("--timeout", type=float, default=DEFAULT_TIMEOUT_S)
    p.add_argument("--json", dest="as_json", action="store_true")
    return p


def fast_main(argv: list[str]) -> int | None:
    """Run `metaskill plan ARGS` and return its exit code, or None if the full CLI should
    handle `argv` (help, or arguments it should report)."""
    try:
        args = _parser().parse_args(argv)
    except _Usage:
        return None
    if args.timeout < 0.01:
        return None
    return run_plan(args.domain, args.problem, args.planner, args.timeout, args.as_json)


def _error(message: str) -> int:
    sys.stderr.write(f"error: {message}\n")
    return 2


def run_plan(domain: Path, problem: Path, planner: str, timeout: float, as_json: bool) -> int:
    """Plan for the files and print the result; the time limit covers reading, grounding and
    search. Returns the exit code: 0 solved, 1 not solved, 2 bad input."""
    t0 = time.perf_counter()
    from domains_store.pddl_parse import PDDLError, parse_domain, parse_problem
    from workers.planning import PlanningTask, make_planner

    try:
        dom_text = domain.read_text()
    except OSError as exc:
        return _error(f"cannot read domain {domain}: {exc.strerror}")
    try:
        prob_text = problem.read_text()
    except OSError as exc:
        return _error(f"cannot read problem {problem}: {exc.strerror}")
    try:
        dom = parse_domain(dom_text)
    except PDDLError as exc:
        return _error(f"{domain}: {exc}")
    try:
        prob = parse_problem(prob_text, dom)
    except PDDLError as exc:
        return _error(f"{problem}: {exc}")
    try:
        p = make_planner(planner, cache=False)
    except KeyError as exc:
        return _error(str(exc.args[0]))
    try:
        remaining = max(0.0, timeout - (time.perf_counter() - t0))
        result = p.solve(PlanningTask.from_problem(dom, prob), remaining)
    finally:
        p.close()
    elapsed = time.perf_counter() - t0
    if as_json:
        data = result.to_json()
        data["time_s"] = round(elapsed, 6)
        sys.stdout.write(json.dumps(data, indent=2) + "\n")
    elif result.solved:
        out = ["(" + " ".join(step) + ")" for step in result.plan]
        out.append(f"; {len(result.plan)} steps, {elapsed:.3f} s")
        sys.stdout.write("\n".join(out) + "\n")
    else:
        sys.stdout.write(f"; {result.status.value}: {result.message}".rstrip(": ") + "\n")
    return 0 if result.solved else 1
