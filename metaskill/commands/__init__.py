"""Command groups of the `metaskill` CLI, one module per area, each with `register(app, bench)`.

Modules import their heavy dependencies inside the commands, so `metaskill --help` stays fast.
"""

#: Modules under `metaskill.commands` whose `register` the CLI calls, in order.
COMMAND_MODULES: tuple[str, ...] = (
    "explore",
    "sim",
    "scene_tools",
    "export",
    "scenes",
    "service",
    "lifelong",
    "soundness",
    "practice",
    "mcp",
    "users",
    "bench_portfolio",
    "bench_ui",
)
