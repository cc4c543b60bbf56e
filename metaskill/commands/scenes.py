"""`metaskill scenes`: the scenes and the scenario table, and what goals may name in a scene."""

from __future__ import annotations

from typing import Annotated, Any

import typer

from metaskill.cli_common import emit, fail, say
from metaskill.commands.options import JsonOpt


def _scene_data(name: str) -> dict[str, Any]:
    """A scene as data: kind, description, variants and, from its initial knowledge, the
    objects with their types, the constants, the predicates and skills with typed parameters."""
    from scenarios.catalog import get_scene
    from scenarios.knowledge import initial_kb, scene_variants

    scene = get_scene(name)
    kb = initial_kb(name)
    out: dict[str, Any] = {
        "name": scene.name,
        "kind": scene.kind,
        "description": scene.description.strip(),
        "variants": list(scene_variants(name)),
    }
    if kb is None:
        return out
    dom = kb.domain
    out["objects"] = {o: list(t) for o, t in kb.objects}
    out["constants"] = dict(dom.constants)
    out["predicates"] = {p.name: [f"{x.name} - {x.type}" for x in p.params] for p in dom.predicates}
    out["skills"] = {a.name: [f"{x.name} - {x.type}" for x in a.parameters] for a in dom.actions}
    return out


app = typer.Typer()


@app.command()
def scenes(
    scene: Annotated[
        str | None, typer.Option(help="Show one scene: its objects, predicates, skills.")
    ] = None,
    as_json: JsonOpt = False,
) -> None:
    """The scenes a goal can be given in, and the scenario table (the paper's Table I)."""
    from scenarios.catalog import UnknownScene, list_scenes
    from scenarios.table import list_scenarios, load_table

    if scene is not None:
        try:
            data = _scene_data(scene)
        except UnknownScene as exc:
            fail(str(exc.args[0]))
        if as_json:
            emit(data)
            return
        say(f"{data['name']} ({data['kind']}): {data['description']}")
        say(f"variants: {', '.join(data['variants']) or 'none'}")
        say("objects:")
        for o, types in data.get("objects", {}).items():
            say(f"  {o:16s} {' '.join(types)}")
        say("constants: " + " ".join(f"{c} - {t}" for c, t in data.get("constants", {}).items()))
        for key in ("predicates", "skills"):
            say(f"{key}:")
            for name, params in data.get(key, {}).items():
                say(f"  ({name} {' '.join(params)})".replace(" )", ")"))
        return
    everything = [_scene_data(s.name) for s in list_scenes()]
    rows = [
        {
            "id": sc.id,
            "scene": sc.scene,
            "goal": sc.goal,
            "title": sc.title,
            "variant": sc.variant,
        }
        for sc in list_scenarios()
    ]
    if as_json:
        emit({"scenes": everything, "scenarios": rows, "scenario_scene": load_table().scene})
        return
    say("scenes (details: metaskill scenes --scene NAME):")
    for s in everything:
        first = s["description"].split(";")[0].split(". ")[0]
        say(f"  {s['name']:14s} {s['kind']:8s} {first}")
        objects, skills = len(s.get("objects", {})), len(s.get("skills", {}))
        variants = ", ".join(s["variants"]) or "none"
        say(f"  {'':14s} {'':8s} {objects} objects, {skills} skills, variants: {variants}")
    say("scenarios (--scenario ID):")
    w = max((len(str(r["id"])) for r in rows), default=3)
    for r in rows:
        variant = f"  [variant {r['variant']}]" if r["variant"] else ""
        say(f"  {r['id']:{w}s} {r['scene']:14s} {r['goal']:28s} {r['title']}{variant}")
