"""Command groups of the `metaskill` CLI, one module per area, each with a module-level Typer
app of its commands (`app`) and of its benchmarks (`bench_app`, under `metaskill bench`);
`metaskill.cli` composes them. Options several commands share are defined once, in
`metaskill.commands.options`.

Modules import their heavy dependencies inside the commands, so `metaskill --help` stays fast.
"""
