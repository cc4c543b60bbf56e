"""`metaskill scene`: a scene's picture, and the tools for scene bundles of one's own
(`validate`, `new`)."""

from __future__ import annotations

import shutil
from pathlib import Path
from typing import Annotated, Any

import typer

from metaskill.cli_common import emit, fail, say
from metaskill.commands import resolve
from metaskill.commands.options import JsonOpt, ScenarioOpt

app = typer.Typer(
    help="A scene's picture (--scenario or --scene), and scene bundles: validate, new.",
    invoke_without_command=True,
)

#: what `scene new` copies from a scene: its spec, domain, table and own assets
BUNDLE_SUFFIXES = (".yaml", ".pddl", ".urdf", ".obj", ".stl", ".dae", ".png", ".jpg", ".mtl")


@app.callback()
def picture_cmd(
    ctx: typer.Context,
    scenario: ScenarioOpt = None,
    scene: Annotated[str | None, typer.Option(help="A scene (see `metaskill scenes`).")] = None,
    variant: Annotated[str | None, typer.Option(help="The scene's variant (with --scene).")] = None,
    out: Annotated[Path, typer.Option(help="PNG file to write.")] = Path("scene.png"),
    goal_state: Annotated[
        bool, typer.Option("--goal-state", help="Run the scenario's oracle first, render its end.")
    ] = False,
    width: Annotated[int, typer.Option(min=64, max=4096)] = 800,
    height: Annotated[int, typer.Option(min=64, max=4096)] = 600,
) -> None:
    """Render a scene (or a scenario's initial or oracle end state) from the fixed camera."""
    if ctx.invoked_subcommand is not None:
        return
    if (scenario is None) == (scene is None):
        fail("give --scenario or --scene (one of them)")
    if goal_state and scenario is None:
        fail("--goal-state runs a scenario's oracle: give --scenario")
    world = _open(scenario, scene, variant)
    try:
        if goal_state:
            from workers.sim.oracle import run_plan

            sc, kb = world[1], world[2]
            conts = [dict(s.continuous) or None for s in sc.oracle]
            run_plan(world[0], kb, sc.plan(), sc.goal_literals(), conts)
        world[0].snapshot_png(out, width, height)
    finally:
        world[0].close()
    say(f"wrote {out}")


def _open(scenario: str | None, scene: str | None, variant: str | None) -> tuple[Any, Any, Any]:
    """(world, scenario or None, knowledge) for the picture."""
    if scenario is not None:
        from workers.sim.oracle import open_for

        sc = resolve.scenario(scenario)
        world, kb = open_for(sc)
        return world, sc, kb
    assert scene is not None
    world, kb = resolve.simulated_scene(
        scene, variant, "scene {scene} is physics-free: it has no camera, so no picture"
    )
    return world, None, kb


@app.command("validate")
def validate_cmd(
    folder: Annotated[Path, typer.Argument(help="The bundle: a folder with a scene.yaml.")],
    picture: Annotated[
        Path | None, typer.Option(help="Where to write the labelled picture (PNG).")
    ] = None,
    as_json: JsonOpt = False,
) -> None:
    """Check a scene bundle: it loads and validates, settles with every object where it is
    declared, every declared grasp is reachable from some base pose, every scenario's oracle
    reaches its goal; render a labelled picture. Exit 1 if a check fails."""
    from workers.sim.validate import validate_bundle

    if not (folder / "scene.yaml").is_file():
        fail(f"{folder}: no scene.yaml (a bundle is a folder with one)")
    target = picture if picture is not None else folder / "picture.png"
    report = validate_bundle(folder, target)
    if as_json:
        emit(report.to_json())
    else:
        for c in report.checks:
            mark = "ok  " if c.ok else "FAIL"
            say(f"{mark} {c.what}" + (f": {c.message}" if c.message else ""))
        if report.picture:
            say(f"picture: {report.picture}")
        failed = sum(not c.ok for c in report.checks)
        verdict = "valid" if report.ok else f"{failed} check{'s' * (failed != 1)} failed"
        say(f"{report.scene or folder}: {verdict} ({report.wall_s:.1f} s)")
    if not report.ok:
        raise typer.Exit(1)


@app.command("new")
def new_cmd(
    name: Annotated[str, typer.Argument(help="The new scene's name (lower case, - and _).")],
    folder: Annotated[Path, typer.Argument(help="Where to write it (a new folder NAME in it).")],
    source: Annotated[str, typer.Option("--from", help="The scene to start from.")] = (
        "rearrangement"
    ),
    with_table: Annotated[
        bool, typer.Option("--table/--no-table", help="Copy the scene's scenario table too.")
    ] = False,
) -> None:
    """Write a starting bundle: a copy of scene --from under the new name (with --table, its
    scenario table too, ids prefixed with the new name: ids are unique across scenes)."""
    import re

    from scenarios.catalog import UnknownScene, get_scene

    if not re.fullmatch(r"[a-z][a-z0-9_\-]{0,62}", name):
        fail(f"scene name {name!r}: lower-case letters, digits, - and _, starting with a letter")
    info = resolve.scene(source)
    try:
        get_scene(name)
        fail(f"a scene {name!r} exists already")
    except UnknownScene:
        pass
    target = folder / name
    if target.exists():
        fail(f"{target} exists already")
    target.mkdir(parents=True)
    for path in sorted(info.folder.rglob("*")):
        relative = path.relative_to(info.folder)
        if path.is_dir() or path.is_symlink() or path.suffix not in BUNDLE_SUFFIXES:
            continue
        if relative.name == "scenarios.yaml":
            if with_table:
                _copy_table(path, target / relative, name)
            continue
        if relative.name == "picture.png":
            continue
        (target / relative).parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(path, target / relative)
    spec = target / "scene.yaml"
    text = spec.read_text(encoding="utf-8")
    spec.write_text(
        re.sub(r"(?m)^name:\s*\S+\s*$", f"name: {name}", text, count=1), encoding="utf-8"
    )
    say(f"wrote {target} (from {source}); check it with: metaskill scene validate {target}")
    say(f"use it with METASKILL_SCENES={folder} (or --scenes {folder})")


def _copy_table(source: Path, target: Path, scene: str) -> None:
    """The scenario table of `source` for scene `scene`: ids (and priors) prefixed with the
    scene's letters and digits, since ids are unique across scenes."""
    import yaml

    data = yaml.safe_load(source.read_text(encoding="utf-8")) or {}
    prefix = "".join(ch for ch in scene if ch.isalnum())
    data["scene"] = scene
    for row in data.get("scenarios", []):
        row["id"] = prefix + str(row["id"])
        if row.get("prior"):
            row["prior"] = prefix + str(row["prior"])
    header = f"# scenario table of scene {scene} (made by `metaskill scene new` from {source})\n"
    target.write_text(header + yaml.safe_dump(data, sort_keys=False), encoding="utf-8")
