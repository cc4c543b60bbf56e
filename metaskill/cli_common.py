"""What every `metaskill` command shares: error exits, output, reading input files."""

from __future__ import annotations

import json
import logging
import sys
from pathlib import Path
from typing import NoReturn

import typer

from domains_store.model import Domain, Problem
from domains_store.pddl_parse import PDDLError, parse_domain, parse_problem

log = logging.getLogger("metaskill")


def fail(message: str, code: int = 2) -> NoReturn:
    """Print a clear error on stderr and exit with `code` (2: bad input)."""
    typer.secho(f"error: {message}", err=True, fg=typer.colors.RED)
    raise typer.Exit(code)


def emit(data: object) -> None:
    """Write JSON to stdout (the one place the CLI writes results)."""
    sys.stdout.write(json.dumps(data, indent=2) + "\n")


def say(text: str) -> None:
    """Write a line of human-readable output to stdout."""
    sys.stdout.write(text + "\n")


def read_text(path: Path, what: str) -> str:
    try:
        return path.read_text()
    except OSError as exc:
        fail(f"cannot read {what} {path}: {exc.strerror}")


def load_domain(path: Path) -> Domain:
    try:
        return parse_domain(read_text(path, "domain"))
    except PDDLError as exc:
        fail(f"{path}: {exc}")


def load_problem(path: Path, domain: Domain) -> Problem:
    try:
        return parse_problem(read_text(path, "problem"), domain)
    except PDDLError as exc:
        fail(f"{path}: {exc}")


def read_plan(path: Path) -> list[tuple[str, ...]]:
    """A plan file: one `(action arg ...)` per line, `;` comments; or a JSON list of lists."""
    text = read_text(path, "plan")
    stripped = text.strip()
    if stripped.startswith("["):
        try:
            data = json.loads(stripped)
            return [tuple(str(x).lower() for x in step) for step in data]
        except (ValueError, TypeError) as exc:
            fail(f"{path}: not a JSON list of steps ({exc})")
    steps = []
    for n, line in enumerate(text.splitlines(), 1):
        line = line.split(";", 1)[0].strip()
        if not line:
            continue
        if not (line.startswith("(") and line.endswith(")")):
            fail(f"{path}: line {n}: expected (action arg ...), got {line!r}")
        words = line[1:-1].split()
        if not words:
            fail(f"{path}: line {n}: empty step")
        steps.append(tuple(w.lower() for w in words))
    return steps
