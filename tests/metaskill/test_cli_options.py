"""Every command's options, as users type them: each command and subcommand takes exactly
the options (and arguments, in capitals) recorded here, in this order, and the commands are
listed in the order recorded here. A change to the CLI's surface shows up as a change of this
file."""

from __future__ import annotations

from typing import Any

import typer

from metaskill.cli import app

#: each command (its words after `metaskill`) and its parameters, in declaration order
OPTIONS: dict[str, tuple[str, ...]] = {
    "": ("--verbose/-v", "--scenes"),
    "bench": (),
    "bench api": (
        "--clients",
        "--requests",
        "--versions",
        "--api-workers",
        "--only",
        "--streams",
        "--fast-submit",
        "--json",
    ),
    "bench explore": (
        "--methods",
        "--scenarios",
        "--scene",
        "--runs",
        "--budget",
        "--jobs",
        "--seed0",
        "--clock",
        "--out",
        "--queue",
        "--priors",
        "--json",
    ),
    "bench faults": (
        "--clients",
        "--fault",
        "--outage-s",
        "--warmup-s",
        "--after-s",
        "--drain-s",
        "--sqlite/--no-sqlite",
        "--json",
    ),
    "bench lifelong": (
        "--goals",
        "--scene",
        "--passes",
        "--method",
        "--budget",
        "--seed",
        "--clock",
        "--separate",
        "--out",
        "--json",
    ),
    "bench planner": (
        "--calls",
        "--driver-calls",
        "--seed",
        "--ipc-dir",
        "--suite",
        "--timeout",
        "--json",
    ),
    "bench portfolio": (
        "--scenarios",
        "--k",
        "--runs",
        "--budget",
        "--method",
        "--clock",
        "--out",
        "--json",
    ),
    "bench sim": ("--repeats", "--json"),
    "bench soundness": (
        "--scenarios",
        "--planners",
        "--kb",
        "--method",
        "--seed",
        "--budget",
        "--clock",
        "--timeout",
        "--out",
        "--json",
    ),
    "bench transfer": (
        "--goals",
        "--practice",
        "--budget",
        "--conjunction-budget",
        "--seed",
        "--clock",
        "--separate",
        "--out",
        "--json",
    ),
    "bench ui": ("--versions", "--jobs", "--requests", "--json"),
    "certify": ("--kb", "--version", "--domain", "--data-dir", "--samples", "--seed", "--json"),
    "execute": (
        "--plan",
        "--scenario",
        "--scene",
        "--variant",
        "--goal",
        "--kb",
        "--version",
        "--domain",
        "--data-dir",
        "--json",
    ),
    "explore": (
        "--goal",
        "--scenario",
        "--scene",
        "--world",
        "--truth",
        "--problem",
        "--domain",
        "--method",
        "--budget",
        "--seed",
        "--clock",
        "--l-max",
        "--prior",
        "--out",
        "--plan-out",
        "--demo",
        "--json",
        "--portfolio",
    ),
    "export": (
        "--out",
        "--kb",
        "--version",
        "--domain",
        "--data-dir",
        "--scenario",
        "--scene",
        "--variant",
        "--goal",
        "--strips",
        "--json",
    ),
    "mcp": ("--url", "--token", "--transport", "--host", "--port"),
    "methods": (),
    "oracle": ("--scenario", "--scene", "--json", "--snapshot"),
    "plan": ("--domain", "--problem", "--planner", "--timeout", "--json"),
    "planners": (),
    "practice": (
        "--kb",
        "--budget",
        "--actions",
        "--out",
        "--method",
        "--seed",
        "--clock",
        "--json",
    ),
    "scene": ("--scenario", "--scene", "--variant", "--out", "--goal-state", "--width", "--height"),
    "scene new": ("NAME", "FOLDER", "--from", "--table/--no-table"),
    "scene validate": ("FOLDER", "--picture", "--json"),
    "scenes": ("--scene", "--json"),
    "serve": ("--host", "--port", "--data-dir", "--workers", "--api-workers", "--scenes"),
    "simulate": ("--domain", "--problem", "--plan", "--json"),
    "users": (),
    "users add": ("NAME", "--role", "--file"),
    "users list": ("--file",),
    "users remove": ("NAME", "--file"),
    "worker": ("--burst/--no-burst", "--name", "--scenes"),
}

#: the commands of the root and of `metaskill bench`, in the order their help lists them
ROOT_ORDER = [
    "plan",
    "planners",
    "methods",
    "simulate",
    "explore",
    "oracle",
    "execute",
    "export",
    "scenes",
    "serve",
    "worker",
    "certify",
    "practice",
    "mcp",
    "bench",
    "scene",
    "users",
]
BENCH_ORDER = [
    "planner",
    "explore",
    "sim",
    "faults",
    "api",
    "lifelong",
    "soundness",
    "transfer",
    "portfolio",
    "ui",
]


def _walk(cmd: Any, path: list[str], out: dict[str, Any]) -> dict[str, Any]:
    out[" ".join(path)] = cmd
    for name, sub in getattr(cmd, "commands", {}).items():
        _walk(sub, [*path, name], out)
    return out


def _parameters(cmd: Any) -> tuple[str, ...]:
    return tuple(
        "/".join([*p.opts, *p.secondary_opts]) if p.opts[0].startswith("-") else p.name.upper()
        for p in cmd.params
    )


def test_every_command_takes_the_recorded_options() -> None:
    commands = _walk(typer.main.get_command(app), [], {})
    assert sorted(commands) == sorted(OPTIONS)
    for path, cmd in commands.items():
        assert _parameters(cmd) == OPTIONS[path], path


def test_commands_are_listed_in_the_recorded_order() -> None:
    root = typer.main.get_command(app)
    assert list(root.commands) == ROOT_ORDER  # type: ignore[attr-defined]
    assert list(root.commands["bench"].commands) == BENCH_ORDER  # type: ignore[attr-defined]
