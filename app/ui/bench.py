"""`metaskill bench explore` runs in the data dir (`<data dir>/bench/...`, any folder with a
`table.md`), newest first, with their tables read from the Markdown the bench writes."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

#: where the UI looks for bench runs, under the data dir
BENCH_DIR = "bench"
#: folders looked at below it (a run's --out may be nested, e.g. bench/2024-05/grid)
MAX_DEPTH = 3


@dataclass(frozen=True)
class Table:
    header: tuple[str, ...]
    rows: tuple[tuple[str, ...], ...]


@dataclass(frozen=True)
class BenchRun:
    """One run's folder: `name` is its path below the bench folder."""

    name: str
    folder: Path
    mtime: float

    @property
    def figure(self) -> Path | None:
        path = self.folder / "figure.png"
        return path if path.is_file() else None

    @property
    def results(self) -> int:
        """How many result rows the run has."""
        path = self.folder / "results.jsonl"
        if not path.is_file():
            return 0
        with path.open() as f:
            return sum(1 for line in f if line.strip())

    def tables(self) -> list[Table]:
        return parse_tables((self.folder / "table.md").read_text())


def _cells(line: str) -> tuple[str, ...]:
    return tuple(c.strip() for c in line.strip().strip("|").split("|"))


def parse_tables(markdown: str) -> list[Table]:
    """The pipe tables of a Markdown text (header, separator, rows)."""
    out: list[Table] = []
    lines = markdown.splitlines()
    i = 0
    while i < len(lines):
        line = lines[i].strip()
        following = lines[i + 1].strip() if i + 1 < len(lines) else ""
        if line.startswith("|") and following.startswith("|") and set(following) <= set("|-: "):
            header = _cells(line)
            rows = []
            i += 2
            while i < len(lines) and lines[i].strip().startswith("|"):
                rows.append(_cells(lines[i]))
                i += 1
            out.append(Table(header, tuple(rows)))
            continue
        i += 1
    return out


def bench_runs(data_dir: Path) -> list[BenchRun]:
    """The bench runs below `<data dir>/bench`, newest first (by their table's time)."""
    root = (data_dir / BENCH_DIR).resolve()
    if not root.is_dir():
        return []
    found = []
    for depth in range(MAX_DEPTH + 1):
        pattern = "/".join(["*"] * depth + ["table.md"])
        for table in root.glob(pattern):
            folder = table.parent
            name = folder.relative_to(root).as_posix() or "."
            found.append(BenchRun(name, folder, table.stat().st_mtime))
    return sorted(found, key=lambda r: (-r.mtime, r.name))
