"""No function in the five packages is longer than 80 lines (issue 32): a long function is
split into named steps whose docstrings say what holds before and after."""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("app", "domains_store", "workers", "scenarios", "metaskill")
MAX_LINES = 80


def long_functions(source: str, limit: int = MAX_LINES) -> list[tuple[str, int, int]]:
    """(name, first line, length) of every function or method in `source` over `limit` lines."""
    out = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
            length = (node.end_lineno or node.lineno) - node.lineno + 1
            if length > limit:
                out.append((node.name, node.lineno, length))
    return out


def test_no_function_is_over_80_lines() -> None:
    found = [
        f"{path.relative_to(ROOT)}:{line} {name} ({length} lines)"
        for package in PACKAGES
        for path in sorted((ROOT / package).rglob("*.py"))
        if "migrations" not in path.parts
        for name, line, length in long_functions(path.read_text(encoding="utf-8"))
    ]
    assert not found, "functions over 80 lines: " + "; ".join(found)


def test_the_check_counts_a_functions_lines() -> None:
    body = "\n".join(f"    x{i} = {i}" for i in range(80))
    assert long_functions(f"def f():\n{body}\n") == [("f", 1, 81)]
    assert long_functions(f"def f():\n{body}\n", limit=81) == []
