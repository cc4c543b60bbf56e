"""What every `metaskill` command shares: error exits, output, reading input files."""

from __future__ import annotations

import json
import logging
import sys
from pathlib import Path
from typing import NoReturn

import typer

from domains_store.defaults import BUDGET_CLOCKS
from domains_store.model import Domain, KnowledgeBase, Problem
from domains_store.pddl_parse import PDDLError, parse_domain, parse_problem

log = logging.getLogger("metaskill")


def fail(message: str, code: int = 2) -> NoReturn:
    """Print a clear error on stderr and exit with `code` (2: bad input)."""
    typer.secho(f"error: {message}", err=True, fg=typer.colors.RED)
    raise typer.Exit(code)


def check_clock(name: str) -> str:
    """`name` if it names a budget clock; a clear error and exit otherwise."""
    if name not in BUDGET_CLOCKS:
        fail(f"unknown clock {name!r}; use {' or '.join(BUDGET_CLOCKS)}")
    return name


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


def load_knowledge(
    kb_file: Path | None,
    version: int | None,
    domain: str | None,
    data_dir: Path | None,
    default_domain: str,
) -> KnowledgeBase | None:
    """The knowledge base a command is given: a JSON file (`--kb`, as `explore --out` writes
    it), or version `version` of a stored domain (`--domain`, default `default_domain`) in the
    store named by DATABASE_URL, else the SQLite file of `--data-dir` (default ./data); None
    if neither is given. Exits with a message naming what is missing or malformed."""
    from domains_store.serialize import loads

    if kb_file is not None and version is not None:
        fail("give --kb or --version, not both")
    from scenarios.knowledge import with_current_skills

    if kb_file is not None:
        try:
            return with_current_skills(loads(read_text(kb_file, "knowledge base")))
        except (ValueError, KeyError, TypeError) as exc:
            fail(f"{kb_file}: not a knowledge base ({exc})")
    if version is None:
        if domain is not None or data_dir is not None:
            fail("--domain and --data-dir choose a stored version: give --version N too")
        return None
    return with_current_skills(_stored_version(version, domain or default_domain, data_dir))


def _stored_version(number: int, domain: str, data_dir: Path | None) -> KnowledgeBase:
    from sqlalchemy.exc import SQLAlchemyError

    from domains_store.db import make_engine, make_sessionmaker
    from domains_store.db.store import (
        DomainNotFound,
        VersionNotFound,
        get_domain,
        get_version,
        load_kb,
    )
    from domains_store.settings import Settings

    settings = Settings()
    if data_dir is not None:
        settings = settings.model_copy(update={"data_dir": data_dir})
    url = settings.resolved_database_url()
    if not settings.database_url:
        path = (settings.data_dir / "metaskill.sqlite").resolve()
        if not path.is_file():
            fail(f"no store at {path}: give the --data-dir that `metaskill serve` used")
    engine = make_engine(url)
    try:
        with make_sessionmaker(engine)() as session:
            try:
                return load_kb(get_version(session, get_domain(session, domain), number))
            except (DomainNotFound, VersionNotFound) as exc:
                fail(str(exc.args[0]))
    except SQLAlchemyError as exc:
        fail(f"cannot read the store ({type(exc).__name__}: {exc})")
    finally:
        engine.dispose()


def use_scenes(folders: list[Path]) -> None:
    """Load the scene bundles in `folders` too, for this process and the ones it starts
    (METASKILL_SCENES); a bad bundle is a clear error naming its file and field."""
    import os

    from scenarios.catalog import SCENES_ENV, SceneBundleError, list_scenes, use_scene_dirs
    from scenarios.table import list_scenarios

    known = [p for p in os.environ.get(SCENES_ENV, "").split(os.pathsep) if p]
    os.environ[SCENES_ENV] = os.pathsep.join([*known, *(str(f.resolve()) for f in folders)])
    use_scene_dirs([])
    try:
        list_scenes()
        list_scenarios()
    except SceneBundleError as exc:
        fail(str(exc))
