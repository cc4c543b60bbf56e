"""The robot's initial knowledge of every scene, from the scene's data alone (no world opened).

Physics-free (`kind: pddl`) scenes: the initial domain over the problem's objects. Simulated
(`kind: pybullet`) scenes: the scene's domain file over the entities its `scene.yaml` lists,
each typed by what the spec says of it (no grasps: `item`; a drawer: a graspable part; else a
loose graspable item), knowing the position `origin`. The simulated world builds the same
knowledge from the live scene (a test keeps the two equal). This module imports neither
PyBullet nor the workers, so the API can check goals against a scene before any job exists.
"""

from __future__ import annotations

import functools
import logging
from dataclasses import replace

from domains_store.model import (
    Action,
    Atom,
    Domain,
    KnowledgeBase,
    Literal,
    MetaAction,
    Position,
    UniversalDelete,
)
from domains_store.pddl_parse import PDDLError, parse_domain, parse_problem
from scenarios.catalog import SceneInfo, get_scene
from scenarios.rearrangement import RearrangementScene, load_rearrangement

log = logging.getLogger(__name__)

#: where the robot starts (the constant `origin` of the simulated scenes' domain)
ORIGIN = Position("origin", (0.0, 0.0, 0.0))
#: the types of a simulated scene's entities, by what they are
FIXED_TYPES = ("item",)
LOOSE_TYPES = ("item", "item-graspable", "item-loose")
PART_TYPES = ("item", "item-graspable", "item-part")


class SceneDataError(ValueError):
    """A scene's files do not load."""


def sim_initial_domain(scene: SceneInfo, domain_file: str) -> Domain:
    """A simulated scene's initial domain. Deletes that execution cannot verify become
    unchecked effects: those of the volatile predicates (the robot does not measure them, it
    forgets them: a moved drawer's `in-reach`) and the navigation actions' deletions of where
    the robot was."""
    domain = parse_domain(scene.read(domain_file))
    vocabulary = scene.vocabulary
    navigation = vocabulary.navigation_actions(domain)
    origin = vocabulary.navigation_parameters[0]
    volatile = set(vocabulary.volatile_predicates)
    actions: list[Action] = []
    for a in domain.actions:
        unchecked = tuple(
            lit
            for lit in a.effects
            if not lit.positive
            and (
                lit.atom.predicate in volatile or (a.name in navigation and origin in lit.atom.args)
            )
        )
        if unchecked:
            a = replace(a, unchecked_effects=unchecked)
        actions.append(a)
    return replace(domain, actions=tuple(actions))


def entity_types(spec: RearrangementScene) -> dict[str, tuple[str, ...]]:
    """Every entity of a simulated scene (objects, then their drawers) with its types."""
    out: dict[str, tuple[str, ...]] = {}
    for obj in spec.objects:
        out[obj.name] = LOOSE_TYPES if obj.grasps else FIXED_TYPES
        for drawer in obj.drawers:
            out[drawer.name] = PART_TYPES if drawer.grasps else FIXED_TYPES
    return out


@functools.lru_cache(maxsize=32)
def entity_models(scene_name: str) -> dict[str, str]:
    """What each entity of a simulated scene is made as (its spec's `model`: `container`,
    `shelf`, `urdf`, ...; a drawer: `drawer`); empty for a physics-free scene. Practice takes
    a piece of furniture's siblings among furniture made alike (the other container)."""
    scene = get_scene(scene_name)
    if not scene.simulated:
        return {}
    spec = load_rearrangement(scene)
    out: dict[str, str] = {}
    for obj in spec.objects:
        out[obj.name] = obj.model
        for drawer in obj.drawers:
            out[drawer.name] = "drawer"
    return out


def sim_kb(
    domain: Domain, object_types: dict[str, tuple[str, ...]], scene: SceneInfo
) -> KnowledgeBase:
    """The KB of the basic skills over a simulated scene's entities (the domain's constants
    stay in the domain; positions are not objects), knowing the position `origin`."""
    constants = {c for c, _ in domain.constants}
    position = scene.vocabulary.position_type
    objects = tuple(
        sorted((o, t) for o, t in object_types.items() if o not in constants and position not in t)
    )
    return KnowledgeBase(domain=domain, objects=objects, positions=(ORIGIN,), scene=scene.name)


def variants(scene: SceneInfo) -> tuple[str, ...]:
    """The names of a scene's initial-state variants, sorted."""
    if scene.simulated:
        return tuple(sorted(load_rearrangement(scene).variants))
    reserved = {scene.truth, scene.initial_domain, scene.problem}
    return tuple(sorted(p.stem for p in scene.folder.glob("*.pddl") if p.name not in reserved))


@functools.lru_cache(maxsize=128)
def scene_kb(scene_name: str, variant: str | None = None) -> KnowledgeBase:
    """The robot's initial knowledge of scene `scene_name` in `variant` (None: the base scene).
    UnknownScene for an unknown scene, KeyError for an unknown variant, SceneDataError if the
    scene's files do not load."""
    return scene_initial_kb(get_scene(scene_name), variant)


def scene_initial_kb(scene: SceneInfo, variant: str | None = None) -> KnowledgeBase:
    """`scene_kb` of a scene given by its info (uncached: a bundle being checked)."""
    if variant is not None and variant not in variants(scene):
        known = ", ".join(variants(scene)) or "none"
        raise KeyError(f"scene {scene.name!r} has no variant {variant!r}; known: {known}")
    try:
        if scene.simulated:
            spec = load_rearrangement(scene)
            domain = sim_initial_domain(scene, spec.domain)
            return sim_kb(domain, entity_types(spec), scene)
        truth = parse_domain(scene.read(scene.truth))
        problem = parse_problem(
            scene.read(scene.problem if variant is None else f"{variant}.pddl"), truth
        )
        initial = parse_domain(scene.read(scene.initial_domain))
    except (OSError, PDDLError, ValueError) as exc:
        raise SceneDataError(f"scene {scene.name} does not load: {exc}") from exc
    return KnowledgeBase(domain=initial, objects=problem.objects, scene=scene.name)


@functools.lru_cache(maxsize=64)
def scene_variants(scene_name: str) -> tuple[str, ...]:
    """The variants of scene `scene_name` (scene files are package data: they do not change);
    UnknownScene for an unknown scene."""
    return variants(get_scene(scene_name))


def variant_ok(scene: SceneInfo, variant: str | None) -> bool:
    """True if `variant` (a checked name) is None or one of the scene's variants."""
    return variant is None or variant in scene_variants(scene.name)


def initial_kb(scene_name: str, variant: str | None = None) -> KnowledgeBase | None:
    """The robot's initial knowledge of a scene in `variant` (None if the variant is unknown or
    the scene's files do not load; that is logged)."""
    try:
        return scene_kb(scene_name, variant)
    except KeyError:
        return None
    except SceneDataError as exc:
        log.error("%s", exc)
        return None


def with_current_skills(kb: KnowledgeBase) -> KnowledgeBase:
    """`kb` with the basic actions of its scene as the scene defines them now: a knowledge base
    stored before the skills' model changed keeps what it learned, and plans with today's
    skills. A meta-action forgets what its steps forget (their universal deletes, over its own
    parameters), so one learned before navigation forgot every other place claims no reach it
    does not have. `kb` unchanged if its scene is unknown or nothing differs."""
    if not kb.scene:
        return kb
    try:
        current = scene_kb(kb.scene)
    except (KeyError, SceneDataError, LookupError):
        return kb
    skills = {a.name: a for a in current.domain.actions}
    stored = {a.name for a in kb.domain.actions}
    actions = tuple(skills.get(a.name, a) for a in kb.domain.actions) + tuple(
        a for a in current.domain.actions if a.name not in stored
    )
    have = {p.name for p in kb.domain.predicates}
    new_predicates = tuple(p for p in current.domain.predicates if p.name not in have)
    predicates = kb.domain.predicates + new_predicates
    if actions == kb.domain.actions and predicates == kb.domain.predicates:
        return kb
    # today's skills may name predicates and types the stored domain did not have yet
    domain = replace(kb.domain, actions=actions, predicates=predicates).with_types(
        current.domain.types
    )
    objects = dict(kb.all_objects())
    new = frozenset(p.name for p in new_predicates)
    metas = tuple(
        _with_new_predicates(domain, _forgetting(domain, _split_steps(domain, objects, m)), new)
        for m in domain.meta_actions
    )
    log.info("knowledge of %s: basic actions brought up to the scene's", kb.scene)
    return replace(kb, domain=replace(domain, meta_actions=metas))


#: basic actions split since knowledge was first stored: a step of the action on an object of
#: the type is now a step of another (a drawer's grasp holds the robot in place: `grasp-part`)
SPLIT_ACTIONS: dict[tuple[str, str], str] = {("grasp", "item-part"): "grasp-part"}


def _split_steps(
    domain: Domain, objects: dict[str, tuple[str, ...]], meta: MetaAction
) -> MetaAction:
    """`meta` with each step of a split action on an object of the split-off type renamed to
    the action that takes it now (`grasp` of a drawer: `grasp-part`)."""
    hierarchy = domain.hierarchy
    types = {p.name: p.type for p in meta.action.parameters}
    steps = []
    for step in meta.steps:
        bound, hidden = dict(step.bindings), dict(step.hidden)
        name = step.action
        for (old, kind), now in SPLIT_ACTIONS.items():
            if name != old or not domain.has_action(now) or "?obj" not in {**bound, **hidden}:
                continue
            of: tuple[str, ...]
            if "?obj" in bound:
                of = (types.get(bound["?obj"], ""),)
            else:
                of = objects.get(str(hidden["?obj"]), ())
            if any(t and hierarchy.known(t) and hierarchy.is_subtype(t, kind) for t in of):
                name = now
        steps.append(step if name == step.action else replace(step, action=name))
    if all(s is t for s, t in zip(steps, meta.steps, strict=True)):
        return meta
    return replace(meta, steps=tuple(steps))


def _with_new_predicates(domain: Domain, meta: MetaAction, new: frozenset[str]) -> MetaAction:
    """`meta` with what its steps need and change of the predicates in `new` (which the stored
    domain lacked, so `meta` says nothing of them): a need no earlier step set becomes a
    precondition, the last value each step left an effect (a sequence that starts by driving
    needs the hand free of parts; one that ends holding a drawer says so)."""
    if not new:
        return meta
    needs: list[Literal] = []
    values: dict[Atom, bool] = {}
    for step in meta.steps:
        if not domain.has_action(step.action):
            continue
        sub = domain.action(step.action)
        binding = {**{k: str(v) for k, v in step.hidden}, **dict(step.bindings)}
        for lit in sub.preconditions:
            if lit.atom.predicate not in new:
                continue
            ground = lit.substitute(binding)
            if ground.atom not in values and ground not in needs:
                needs.append(ground)
        changed = [lit.substitute(binding) for lit in sub.effects if lit.atom.predicate in new]
        for lit in sorted(changed, key=lambda lit: lit.positive):  # deletes before adds
            values[lit.atom] = lit.positive
    if not needs and not values:
        return meta
    effects = tuple(Literal(atom, value) for atom, value in values.items())
    action = replace(
        meta.action,
        preconditions=(*meta.action.preconditions, *needs),
        effects=(*meta.action.effects, *effects),
    )
    return replace(meta, action=action)


def _forgetting(domain: Domain, meta: MetaAction) -> MetaAction:
    """`meta` with the universal deletes of its steps it lacks, over its own parameters."""
    have = {(u.atom.predicate, u.atom.args) for u in meta.action.universal_deletes}
    taken = {p.name for p in meta.action.parameters}
    extra: list[UniversalDelete] = []
    for step in meta.steps:
        if not domain.has_action(step.action):
            continue
        sub = domain.action(step.action)
        bound, hidden = dict(step.bindings), dict(step.hidden)
        for u in sub.universal_deletes:
            terms = []
            for t in u.atom.args:
                if t in u.variable_names:
                    terms.append(t if t not in taken else f"{t}-any")
                elif t in bound:
                    terms.append(bound[t])
                elif isinstance(hidden.get(t), str):
                    terms.append(str(hidden[t]))
                else:
                    terms.append(t)
            rename = dict(zip(u.atom.args, terms, strict=True))
            variables = tuple(replace(v, name=rename[v.name]) for v in u.variables)
            lifted = UniversalDelete(variables, Atom(u.atom.predicate, tuple(terms)))
            key = (lifted.atom.predicate, lifted.atom.args)
            if key not in have:
                have.add(key)
                extra.append(lifted)
    if not extra:
        return meta
    action = replace(meta.action, universal_deletes=(*meta.action.universal_deletes, *extra))
    return replace(meta, action=action)
