"""Options that several `metaskill` commands take, each defined once.

Each alias is `Annotated[type, typer.Option(...)]`: a command declares `seed: SeedOpt = 0`, so
the flag's name, help text and limits are written here and the default stays beside the
command (defaults differ between commands; the aliases do not hold one). Options whose help
says something particular to one command stay in that command.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

#: `--json`: the result as JSON on stdout instead of lines for a person
JsonOpt = Annotated[bool, typer.Option("--json", help="Print JSON.")]
#: `--json` of the commands whose result is a report
JsonReportOpt = Annotated[bool, typer.Option("--json", help="Print the report as JSON.")]

SeedOpt = Annotated[int, typer.Option("--seed", help="Random seed.")]

#: what a budget counts, for the commands whose help explains the three clocks
ClockOpt = Annotated[
    str,
    typer.Option(
        "--clock",
        help="What --budget counts: 'wall' seconds, 'cpu' seconds of this run and "
        "its planner, or 'work' (counted work in reference CPU seconds: the same "
        "result on any machine).",
    ),
]
#: what a budget counts, in short
ShortClockOpt = Annotated[
    str, typer.Option("--clock", help="What --budget counts: 'wall', 'cpu' or 'work'.")
]

# A knowledge base: saved to a file (`--kb`), or a version in the service's store.
KbOpt = Annotated[Path | None, typer.Option("--kb", help="Knowledge base JSON (`explore --out`).")]
VersionOpt = Annotated[
    int | None, typer.Option("--version", help="Stored version N of --domain instead.", min=1)
]
StoredDomainOpt = Annotated[
    str | None, typer.Option("--domain", help="Stored domain (default: the scene's name).")
]
StoreOpt = Annotated[
    Path | None,
    typer.Option("--data-dir", help="The store of `metaskill serve` (default: ./data)."),
]

#: scene bundles a service process loads besides the package's
ScenesOpt = Annotated[
    list[Path] | None,
    typer.Option("--scenes", help="A folder of scene bundles to load too (repeatable)."),
]

#: a row of the scenario table, whose scene, variant and goal a command takes
ScenarioOpt = Annotated[
    str | None,
    typer.Option(
        "--scenario",
        help="Scenario id (see `metaskill scenes`): its scene, variant, goal and positions.",
    ),
]
VariantOpt = Annotated[str | None, typer.Option("--variant", help="The scene's variant.")]
#: a curriculum for `bench lifelong` and `bench transfer` (the backslashes keep rich from
#: reading the brackets as markup)
CurriculumOpt = Annotated[
    Path | None,
    typer.Option(
        "--goals",
        help="Curriculum file: a scenario id or goal literals \\[variant=NAME] \\[l_max=N] "
        "per line (default: the scenario table in table order).",
    ),
]
ScenarioIdsOpt = Annotated[str, typer.Option("--scenarios", help="Comma-separated scenario ids.")]

# the service's processes and load
ApiWorkersOpt = Annotated[int, typer.Option("--api-workers", help="API processes.", min=1)]
ClientsOpt = Annotated[int, typer.Option("--clients", help="Concurrent clients.", min=1)]
