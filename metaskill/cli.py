"""The `metaskill` command line: the root app and its options, composed of the command
modules' apps (`metaskill.commands`)."""

from __future__ import annotations

import logging
import sys
from pathlib import Path
from typing import Annotated, Any

import typer


def _flags_without_a_type() -> None:
    """typer 0.29 shows `<bool>` beside on/off flags in help, as if they took a value; show
    nothing there (flags such as --json take none)."""
    from typer.core import TyperOption

    shown = getattr(TyperOption, "display_type_rich", None)
    if shown is None or getattr(shown, "_flags_fixed", False):
        return  # older typer shows flags as flags

    def display_type_rich(self: TyperOption, ctx: Any) -> str | None:
        if self.is_flag and not self.count:
            return None
        return shown(self, ctx)

    display_type_rich._flags_fixed = True  # type: ignore[attr-defined]
    setattr(TyperOption, "display_type_rich", display_type_rich)  # noqa: B010


_flags_without_a_type()

app = typer.Typer(
    help="A mobile manipulator that extends its own symbolic skill set.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)
bench_app = typer.Typer(help="Benchmarks that print numbers.", no_args_is_help=True)


@app.callback()
def _main(
    verbose: Annotated[bool, typer.Option("--verbose", "-v", help="Log debug messages.")] = False,
    scenes: Annotated[
        list[Path] | None,
        typer.Option(
            "--scenes",
            help="A folder of scene bundles (or a bundle) to load besides the package's and "
            "METASKILL_SCENES' (repeatable; `serve` passes it on to its workers).",
        ),
    ] = None,
) -> None:
    logging.basicConfig(
        level=logging.DEBUG if verbose else logging.WARNING,
        format="%(asctime)s %(levelname)s %(name)s: %(message)s",
        stream=sys.stderr,
    )
    if scenes:
        from metaskill.cli_common import use_scenes

        use_scenes(scenes)


def _compose() -> None:
    """Add every command module's commands to `app` and its benchmarks to `bench`, in the
    order the help lists them."""
    from metaskill.commands import (
        bench_portfolio,
        bench_service,
        bench_ui,
        explore,
        export,
        lifelong,
        mcp,
        planning,
        practice,
        scene_tools,
        scenes,
        service,
        sim,
        soundness,
        users,
    )

    for module in (planning, explore, sim, export, scenes, service, soundness, practice, mcp):
        app.add_typer(module.app)
    benchmarks = (planning, explore, sim, bench_service, lifelong, soundness, practice)
    for module in (*benchmarks, bench_portfolio):
        bench_app.add_typer(module.bench_app)
    ui = typer.Typer()  # `bench ui` registers itself on the app it is given
    bench_ui.register(typer.Typer(), ui)
    bench_app.add_typer(ui)
    app.add_typer(bench_app, name="bench")
    app.add_typer(scene_tools.app, name="scene")
    app.add_typer(users.app, name="users")


_compose()


def main() -> None:
    """The full CLI (the console script enters through `metaskill.entry`)."""
    app()


if __name__ == "__main__":
    main()
