"""The five variants' grid as a Markdown table: learned per scenario and method, beside issue
5's grid (`docs/bench/results.jsonl`: reached, and re-planned) on the same seeds.

Usage: python docs/bench/grid_table.py RESULTS.jsonl [RESULTS.jsonl ...]
Later files win for a (method, scenario, seed) that several hold.
"""

from __future__ import annotations

import json
import statistics
import sys
from pathlib import Path

METHODS = ("OA", "ONA", "OFL", "OFLA", "OD")
BEFORE = Path(__file__).resolve().parent / "results.jsonl"


def _rows(paths: list[str]) -> dict[tuple[str, str, int], dict[str, object]]:
    out: dict[tuple[str, str, int], dict[str, object]] = {}
    for p in paths:
        for line in Path(p).read_text().splitlines():
            r = json.loads(line)
            out[(r["method"], r["scenario"], int(r["seed"]))] = r
    return out


def main(paths: list[str]) -> None:
    now = _rows(paths)
    before = _rows([str(BEFORE)])
    scenarios = sorted({k[1] for k in now})
    head = [
        "scenario",
        *METHODS,
        "all: learned now",
        "median s",
        "reached before",
        "re-planned before",
    ]
    lines = ["| " + " | ".join(head) + " |", "|" + " --- |" * len(head)]
    tot = [0, 0, 0, 0, 0]
    for sc in scenarios:
        cells = []
        learned = runs = reached = replanned = 0
        times = []
        for m in METHODS:
            rs = [r for k, r in now.items() if k[0] == m and k[1] == sc]
            ok = sum(bool(r["learned"]) for r in rs)
            cells.append(f"{ok}/{len(rs)}")
            learned += ok
            runs += len(rs)
            times += [float(r["time_to_success_s"]) for r in rs if r["learned"]]
            for r in rs:
                b = before.get((m, sc, int(r["seed"])))
                if b is not None:
                    reached += bool(b["success"])
                    replanned += bool(b["success"] and b.get("solved_by_planning_after"))
        med = f"{statistics.median(times):.1f}" if times else "-"
        lines.append(
            f"| {sc} | "
            + " | ".join(cells)
            + f" | {learned}/{runs} | {med} | {reached}/{runs} | {replanned}/{runs} |"
        )
        for i, v in enumerate((learned, runs, reached, replanned)):
            tot[i] += v
    n = tot[1]
    lines.append(
        "| **all** |"
        + " |" * len(METHODS)
        + f" **{tot[0]}/{n}** | | **{tot[2]}/{n}** | **{tot[3]}/{n}** |"
    )
    sys.stdout.write("\n".join(lines) + "\n")


if __name__ == "__main__":
    main(sys.argv[1:])
