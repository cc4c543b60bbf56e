"""Job rows are written by one module, `domains_store.db.lifecycle`: the source of the five
packages is read with `ast` for every other write of a `Job` (an `update`, `insert` or `delete`
of it, a `Job(...)` row, its table, a row added to a session or changed in place)."""

from __future__ import annotations

import ast
from collections.abc import Iterator
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("app", "domains_store", "workers", "scenarios", "metaskill")
LIFECYCLE = "domains_store/db/lifecycle.py"
#: where the model is defined (and imported from)
MODELS = {"domains_store.db.models", "domains_store.db"}
#: functions that make a new Job row for the caller to add (`lifecycle.create` adds it)
BUILDERS = {"queued_job", "certify_job", "practice_job"}


def _job_names(tree: ast.AST) -> set[str]:
    """The names under which the module imports the `Job` model."""
    return {
        alias.asname or alias.name
        for node in ast.walk(tree)
        if isinstance(node, ast.ImportFrom) and node.module in MODELS
        for alias in node.names
        if alias.name == "Job"
    }


def _is_job(node: ast.expr | None, names: set[str]) -> bool:
    """`node` is the Job model."""
    return isinstance(node, ast.Name) and node.id in names


def _callee(call: ast.Call) -> str:
    func = call.func
    return func.id if isinstance(func, ast.Name) else getattr(func, "attr", "")


def _scopes(tree: ast.Module) -> Iterator[ast.AST]:
    """The module's own statements, then each function (a method, a nested one) whole."""
    yield ast.Module(
        body=[n for n in tree.body if not isinstance(n, ast.FunctionDef | ast.AsyncFunctionDef)],
        type_ignores=[],
    )
    yield from (n for n in ast.walk(tree) if isinstance(n, ast.FunctionDef | ast.AsyncFunctionDef))


def _rows(scope: ast.AST, names: set[str]) -> dict[str, str]:
    """Variables of `scope` bound to a Job row: name -> what made it (`Job`, a builder, a
    session's `get(Job, ...)`)."""
    out: dict[str, str] = {}
    for node in ast.walk(scope):
        if not (isinstance(node, ast.Assign) and isinstance(node.value, ast.Call)):
            continue
        call, made = node.value, ""
        if _is_job(call.func, names):
            made = "Job"
        elif _callee(call) in BUILDERS:
            made = _callee(call)
        elif _callee(call) == "get" and call.args and _is_job(call.args[0], names):
            made = "get(Job)"
        for target in node.targets:
            if made and isinstance(target, ast.Name):
                out[target.id] = made
    return out


def _models_looped(scope: ast.AST, names: set[str]) -> set[str]:
    """Loop variables of `scope` that run over a tuple or list naming Job."""
    return {
        node.target.id
        for node in ast.walk(scope)
        if isinstance(node, ast.For)
        and isinstance(node.target, ast.Name)
        and isinstance(node.iter, ast.Tuple | ast.List)
        and any(_is_job(e, names) for e in node.iter.elts)
    }


def _write(node: ast.AST, names: set[str], rows: dict[str, str], models: set[str]) -> str:
    """What `node` writes of Job rows ("update(Job)", "Job(...)", ...), or ""."""
    if isinstance(node, ast.Attribute) and node.attr == "__table__":
        return "Job.__table__" if _is_job(node.value, names) else ""
    if isinstance(node, ast.Call):
        callee, first = _callee(node), node.args[0] if node.args else None
        if _is_job(node.func, names):
            return "Job(...)"
        looped = isinstance(first, ast.Name) and first.id in models
        if callee in ("update", "insert", "delete") and (_is_job(first, names) or looped):
            return f"{callee}(Job)"
        if callee in ("delete", "add", "add_all", "merge") and isinstance(first, ast.Name):
            return f"{callee}({rows[first.id]})" if first.id in rows else ""
    if isinstance(node, ast.Assign | ast.AugAssign):
        for target in node.targets if isinstance(node, ast.Assign) else [node.target]:
            value = target.value if isinstance(target, ast.Attribute) else None
            if isinstance(value, ast.Name) and value.id in rows:
                return f"{rows[value.id]}.{getattr(target, 'attr', '')} ="
    return ""


def job_writes(source: str) -> list[str]:
    """What in `source` writes Job rows, one entry per place, in the order of the source."""
    tree = ast.parse(source)
    names = _job_names(tree)
    found: set[tuple[int, int, str]] = set()
    for scope in _scopes(tree):
        rows, models = _rows(scope, names), _models_looped(scope, names)
        for node in ast.walk(scope):
            write = _write(node, names, rows, models)
            if write:
                found.add((getattr(node, "lineno", 0), getattr(node, "col_offset", 0), write))
    return [write for _, _, write in sorted(found)]


def all_job_writes() -> set[tuple[str, str]]:
    """(file, write) for every write of Job rows in the five packages but the lifecycle's."""
    out: set[tuple[str, str]] = set()
    for package in PACKAGES:
        for path in sorted((ROOT / package).rglob("*.py")):
            rel = path.relative_to(ROOT).as_posix()
            if rel != LIFECYCLE:
                out |= {(rel, w) for w in job_writes(path.read_text(encoding="utf-8"))}
    return out


def test_job_rows_are_written_by_the_lifecycle_only() -> None:
    extra = all_job_writes()
    assert not extra, f"job rows written outside {LIFECYCLE}: {sorted(extra)}"


def test_the_scan_sees_every_kind_of_write() -> None:
    source = """
from sqlalchemy import delete, insert, update
from domains_store.db.models import Job as J, JobStatus

TABLE = J.__table__

def writes(session, job_id):
    session.execute(update(J).where(J.id == job_id).values(status="failed"))
    session.execute(insert(J).values(id=job_id))
    session.execute(delete(J))
    session.add(J(id=job_id))
    job = session.get(J, job_id)
    job.status = "cancelled"
    session.delete(job)
    cert = certify_job("d", "pantry", 1, settings)
    session.add(cert)
    for model in (J, Other):
        session.execute(update(model).values(domain="new"))

def reads(session, job_id):
    return session.scalar(select(J.status).where(J.id == job_id)), JobStatus.QUEUED
"""
    assert sorted(job_writes(source)) == sorted(
        [
            "Job.__table__",
            "update(Job)",
            "insert(Job)",
            "delete(Job)",
            "Job(...)",
            "get(Job).status =",
            "delete(get(Job))",
            "add(certify_job)",
            "update(Job)",
        ]
    )
    assert list(job_writes("from rq.job import Job\njob = Job.fetch('x')\njob.cancel()\n")) == []
