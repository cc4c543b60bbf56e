"""Sampling of key actions and their parameters (Algorithm 1's SampleSequence/SampleParameters).

Objects come from the relevant entities (the goal's and those near them), positions are drawn
in the inflated bounding box of a relevant entity, continuous skill parameters (a `move`'s
direction and distance) from the ranges the world declares. Bindings are drawn uniformly
among those whose static preconditions hold, so no sample is wasted on, say, a grasp id the
object does not have or two waypoints that are not connected.
"""

from __future__ import annotations

import functools
import random
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass

from domains_store.model import (
    Action,
    Atom,
    Domain,
    HiddenValue,
    KnowledgeBase,
    Literal,
    Position,
)
from scenarios.vocabulary import SceneVocabulary
from workers.explore.positions import Anchor, PositionPool
from workers.explore.step import Step
from workers.planning.grounding import fluent_predicates
from workers.world import Box, ContinuousParam, GeometricWorld, World

_MAX_BINDINGS = 20000
#: partial bindings `candidate_bindings` tries at most (a relaxed learned action with many
#: parameters over many objects must not stall sampling: enumeration is bounded)
MAX_BINDING_NODES = 200_000


@dataclass(frozen=True)
class Sampler:
    """What drawing a position, a binding or a skill's continuous values uses: the world (its
    geometry and its skills' ranges), the random source, the pool drawn positions go to, and
    the scene's vocabulary (which parameters are positions)."""

    world: World
    rng: random.Random
    positions: PositionPool
    vocabulary: SceneVocabulary


@functools.lru_cache(maxsize=256)
def static_predicates(domain: Domain) -> frozenset[str]:
    """Predicates no action of `domain` changes (for the robot they are facts of the world)."""
    fluent = fluent_predicates(domain)
    return frozenset(p.name for p in domain.predicates if p.name not in fluent)


def draw_key_actions(
    rng: random.Random,
    allowed: Sequence[str],
    n: int,
    navigation: frozenset[str],
    before: str | None = None,
    after: str | None = None,
    navigation_last: bool = True,
) -> list[str]:
    """`n` action names drawn uniformly from `allowed`, with two navigation rules where a
    non-navigation action is allowed: none directly after a navigation (`before` is the action
    in front of the first drawn one), since the second would undo the first (MCTS prunes the
    same); and, without `navigation_last`, none last when nothing (`after`) follows: the goal is
    tested after every step, so a final navigation only matters for a goal about where the
    robot is."""
    others = [a for a in allowed if a not in navigation]
    out: list[str] = []
    previous = before
    for i in range(n):
        pool: Sequence[str] = allowed
        follows_nav = previous in navigation
        last = i == n - 1
        before_nav = last and after in navigation
        ends = last and after is None and not navigation_last
        if others and (follows_nav or before_nav or ends):
            pool = others
        previous = rng.choice(pool)
        out.append(previous)
    return out


def relevant_objects(
    world: World,
    initial_state: int,
    kb: KnowledgeBase,
    entities: Sequence[str],
    radius: float,
) -> tuple[str, ...]:
    """The goal entities plus the known objects within `radius` of them in the world's saved
    `initial_state`, sorted. After: the world is in that state.

    Measured from the initial state, not the current one: after a phase the world is where
    its last run left it (a cube moved next to another container), and a later phase would
    search around the wrong objects."""
    known = set(kb.object_types) | {c for c, _ in kb.domain.constants}
    world.restore(initial_state)
    near = set(world.objects_near(list(entities), radius))
    out = (set(entities) | near) & known
    return tuple(sorted(out))


def sample_position(
    sampler: Sampler,
    relevant: Sequence[str],
    inflation: float,
    prefer: Sequence[str] = (),
    prefer_probability: float = 0.0,
) -> Position | None:
    """A fresh position, uniform in the region of a random relevant entity (`_region`: its
    bounding box inflated by `inflation` metres on every side, or an open drawer's bin), with
    z kept above the arm's reach floor. With probability `prefer_probability` the entity is
    drawn from `prefer` (the goal entities) instead, where a goal's position most likely is.

    None if the world has no geometry (the physics-free world). After: the position is in
    `sampler.positions`, with its anchor."""
    world = sampler.world
    if not isinstance(world, GeometricWorld):
        return None
    rng = sampler.rng
    pool = list(relevant)
    if prefer and rng.random() < prefer_probability:
        pool = list(prefer)
    regions = []
    for name in pool:
        region = _region(world, name, inflation)
        if region is not None:
            regions.append((name, region))
    if not regions:
        return None
    entity, region = rng.choice(regions)
    u = (rng.random(), rng.random(), rng.random())
    return sampler.positions.new(_in_box(world, region, u), Anchor(entity, u, inflation))


def _region(world: GeometricWorld, entity: str, inflation: float) -> Box | None:
    """Where positions relative to `entity` are drawn, as it is now: its receptacle, if the
    world names one, inflated in height only (a point beside a drawer's bin or over its front
    plate puts an object outside the drawer, one deep in the cupboard pushes into the
    corpus); otherwise its bounding box inflated by `inflation` on every side. None for an
    entity the world does not know."""
    i = inflation
    try:
        receptacle = world.receptacle(entity)
        if receptacle is not None:
            (x0, y0, z0), (x1, y1, z1) = receptacle
            return (x0, y0, z0 - i), (x1, y1, z1 + i)
        (x0, y0, z0), (x1, y1, z1) = world.bounding_box(entity)
    except (KeyError, ValueError):
        return None
    return (x0 - i, y0 - i, z0 - i), (x1 + i, y1 + i, z1 + i)


def _in_box(
    world: GeometricWorld, region: Box, u: tuple[float, float, float]
) -> tuple[float, float, float]:
    """The point at fractions `u` of `region`, z above the arm's reach floor."""
    (x0, y0, z0), (x1, y1, z1) = region
    z_floor = float(world.arm_base_z) - 0.15
    lo = (x0, y0, max(z0, z_floor))
    hi = (x1, y1, max(z1, lo[2] + 0.01))
    x, y, z = (round(a + f * (b - a), 4) for a, b, f in zip(lo, hi, u, strict=True))
    return (x, y, z)


def redraw_position(sampler: Sampler, name: str) -> Position | None:
    """A new position drawn like sampled position `name`, at the same place relative to its
    entity's region as the region is now (a drawer that was opened since, an object that
    was moved); None if `name` was not sampled, its entity has no region now, or the region
    has not moved."""
    anchor = sampler.positions.anchor(name)
    world = sampler.world
    if anchor is None or not isinstance(world, GeometricWorld):
        return None
    region = _region(world, anchor.entity, anchor.inflation)
    if region is None:
        return None
    xyz = _in_box(world, region, anchor.fractions)
    old = sampler.positions.get(name)
    if old is not None and tuple(old.xyz) == xyz:
        return None  # the region has not moved: the position stands
    return sampler.positions.new(xyz, anchor)


def transfer_position(
    sampler: Sampler,
    xyz: tuple[float, float, float],
    recorded: Mapping[str, str],
    now: Mapping[str, str],
    margin: float = 0.02,
    above: float = 0.3,
) -> Position | None:
    """A learned position carried over to other objects. Its anchor is the object of
    `recorded` with the smallest footprint that holds `xyz` (x and y within `margin` of the
    box, z from the box's bottom to `above` its top: a place position is above what it puts
    into). If `now` binds the anchor's parameter to another object, the result is at the same
    place relative to that object's box (x and y as fractions of the footprint, z as height
    over the top): inside container2 where it was inside container1. None if the anchor is
    unchanged, there is none, or the world has no geometry."""
    world = sampler.world
    if not isinstance(world, GeometricWorld):
        return None
    best: tuple[float, str, Box] | None = None
    for param, obj in recorded.items():
        box = _box_or_none(world, obj)
        if box is None:
            continue
        lo, hi = box
        inside_xy = all(lo[i] - margin <= xyz[i] <= hi[i] + margin for i in range(2))
        if inside_xy and lo[2] - margin <= xyz[2] <= hi[2] + above:
            area = (hi[0] - lo[0] + 2 * margin) * (hi[1] - lo[1] + 2 * margin)
            if best is None or area < best[0]:
                best = (area, param, box)
    if best is None:
        return None
    _, param, (lo, hi) = best
    target = now.get(param)
    if target is None or target == recorded[param]:
        return None
    new_box = _box_or_none(world, target)
    if new_box is None:
        return None
    nlo, nhi = new_box
    u = [(xyz[i] - (lo[i] - margin)) / (hi[i] - lo[i] + 2 * margin) for i in range(2)]
    x, y = (round(nlo[i] - margin + u[i] * (nhi[i] - nlo[i] + 2 * margin), 4) for i in range(2))
    z = round(xyz[2] - hi[2] + nhi[2], 4)
    return sampler.positions.new((x, y, z))


def _box_or_none(world: GeometricWorld, name: str) -> Box | None:
    try:
        return world.bounding_box(name)
    except (KeyError, ValueError):
        return None


def sample_continuous(
    rng: random.Random, specs: Sequence[ContinuousParam]
) -> tuple[tuple[str, HiddenValue], ...]:
    """Values for a skill's continuous parameters."""
    out: list[tuple[str, HiddenValue]] = []
    for spec in specs:
        if spec.kind == "vector" and spec.choices:
            out.append((spec.name, tuple(float(x) for x in rng.choice(spec.choices))))
        else:
            out.append((spec.name, round(rng.uniform(spec.low, spec.high), 4)))
    return tuple(out)


def continuous_specs(world: World, action: str) -> tuple[ContinuousParam, ...]:
    """The continuous parameters the world declares for skill `action`."""
    return tuple(world.continuous_parameters(action))


def _static_ok(lit: Literal, binding: Mapping[str, str], state: frozenset[Atom]) -> bool:
    atom = lit.atom.substitute(binding)
    if atom.predicate == "=":
        return (atom.args[0] == atom.args[1]) == lit.positive
    return (atom in state) == lit.positive


def candidate_bindings(
    kb: KnowledgeBase,
    action: Action,
    fixed: Mapping[str, str],
    relevant: Sequence[str],
    state: frozenset[Atom],
    skip: Sequence[str] = (),
    now: frozenset[Atom] | None = None,
    max_nodes: int = MAX_BINDING_NODES,
) -> Iterator[dict[str, str]]:
    """Bindings of `action`'s parameters (at most `max_nodes` partial ones are tried): `fixed`
    ones as given, the others over relevant
    objects of the right type (all objects of that type if none is relevant), keeping only
    bindings whose static and equality preconditions hold in `state`. Parameters in `skip`
    are left out (and so are the preconditions that mention them). Given the atoms that hold
    `now`, bindings with a fluent precondition that is false now and `achievable` by no
    action are left out too."""
    static = static_predicates(kb.domain)
    skipped = set(skip)
    params = tuple(p for p in action.parameters if p.name not in skipped)
    relevant_set = set(relevant)
    domains: list[tuple[str, ...]] = []
    for p in params:
        if p.name in fixed:
            domains.append((fixed[p.name],))
            continue
        typed = kb.objects_of_type(p.type)
        near = tuple(o for o in typed if o in relevant_set)
        domains.append(near or typed)
    index = {p.name: i for i, p in enumerate(params)}
    checks: list[list[Literal]] = [[] for _ in params]
    for lit in action.preconditions:
        if lit.atom.predicate != "=" and lit.atom.predicate not in static:
            continue
        if skipped.intersection(lit.atom.args):
            continue
        vars_ = [index[a] for a in lit.atom.args if a in index]
        if vars_:
            checks[max(vars_)].append(lit)
    # Fluent preconditions over bound parameters that do not hold now must be achievable.
    needed = [
        lit.atom
        for lit in action.preconditions
        if now is not None
        and lit.positive
        and lit.atom.predicate != "="
        and lit.atom.predicate not in static
        and not skipped.intersection(lit.atom.args)
    ]
    holding = now if now is not None else frozenset()
    # A learned action's parameters stand for distinct objects of the sequence it was learned
    # from; two of them bound to one object is a sample that cannot mean anything.
    distinct = kb.domain.meta_action(action.name) is not None
    constants = {c for c, _ in kb.domain.constants}
    binding: dict[str, str] = {}
    visited = [0]

    def rec(i: int) -> Iterator[dict[str, str]]:
        visited[0] += 1
        if visited[0] > max_nodes:
            return
        if i == len(params):
            if distinct:
                values = [v for v in binding.values() if v not in constants]
                if len(values) != len(set(values)):
                    return
            for atom in needed:
                ground = atom.substitute(binding)
                if ground not in holding and not achievable(kb.domain, ground, state):
                    return
            yield dict(binding)
            return
        for obj in domains[i]:
            binding[params[i].name] = obj
            if all(_static_ok(lit, binding, state) for lit in checks[i]):
                yield from rec(i + 1)
        binding.pop(params[i].name, None)

    yield from rec(0)


@functools.lru_cache(maxsize=64)
def _achievers(domain: Domain, predicate: str) -> tuple[tuple[Action, Atom], ...]:
    """(action, lifted positive effect) pairs of `domain` that add atoms of `predicate`."""
    return tuple(
        (a, lit.atom)
        for a in domain.all_actions()
        for lit in a.effects
        if lit.positive and lit.atom.predicate == predicate
    )


def achievable(domain: Domain, atom: Atom, state: frozenset[Atom]) -> bool:
    """False only if no action can add `atom`: every action with an effect that unifies with
    it has a static precondition, over the variables the unification binds, that is false in
    `state` (e.g. grasping with a grasp id the object does not have). A necessary condition,
    so a False never prunes a sample the planner could complete."""
    static = static_predicates(domain)
    for action, effect in _achievers(domain, atom.predicate):
        binding: dict[str, str] = {}
        ok = True
        for var, value in zip(effect.args, atom.args, strict=True):
            if var.startswith("?"):
                if binding.setdefault(var, value) != value:
                    ok = False
                    break
            elif var != value:
                ok = False
                break
        if not ok:
            continue
        for lit in action.preconditions:
            if lit.atom.predicate != "=" and lit.atom.predicate not in static:
                continue
            if not all(a in binding or not a.startswith("?") for a in lit.atom.args):
                continue
            if not _static_ok(lit, binding, state):
                ok = False
                break
        if ok:
            return True
    return False


def sample_action(
    sampler: Sampler,
    kb: KnowledgeBase,
    action_name: str,
    given: Mapping[str, str],
    relevant: Sequence[str],
    state: frozenset[Atom],
    inflation: float,
    reuse_positions: Mapping[str, Sequence[str]] | None = None,
    reuse_probability: float = 0.0,
    prefer: Sequence[str] = (),
    prefer_probability: float = 0.0,
    obstacle_bias: float = 0.0,
    prefer_object_probability: float = 0.0,
) -> Step | None:
    """One parameterised action: a uniformly chosen binding of the object parameters whose
    static preconditions hold (with `prefer_object_probability`, one among those that name a
    `prefer`red entity, if any do), then positions (a learned one with `reuse_probability`, else a
    fresh sample, drawn at a `prefer`red entity with `prefer_probability` unless that entity is
    an argument of the action itself: nobody places the cube at the cube). None if no binding
    satisfies the static preconditions or the world has no geometry for a position."""
    action = kb.domain.action(action_name)
    fixed: dict[str, str] = {k if k.startswith("?") else f"?{k}": v for k, v in given.items()}
    vocabulary = sampler.vocabulary
    free_positions = _free_positions(kb, action, fixed, vocabulary)
    rng = sampler.rng
    work_kb = sampler.positions.add_to(kb, [v for v in fixed.values() if v in sampler.positions])
    options = _binding_options(work_kb, action, fixed, relevant, state, vocabulary)
    if not options:
        return None
    if obstacle_bias and rng.random() < obstacle_bias:
        # Bindings for which a negative precondition is false now: something is in the way,
        # which is the situation a learned action's chained preconditions were learned in.
        blocked = [b for b in options if _blocked(action, b, state)]
        options = tuple(blocked) or options
    if prefer and prefer_object_probability and rng.random() < prefer_object_probability:
        wanted = set(prefer)
        options = tuple(b for b in options if wanted.intersection(b.values())) or options
    binding = dict(rng.choice(options))
    used = set(binding.values())
    for name in free_positions:
        reuse = (reuse_positions or {}).get(name, ())
        if reuse and rng.random() < reuse_probability:
            binding[name] = rng.choice(sorted(reuse))
            continue
        targets = [e for e in prefer if e not in used]
        pos = sample_position(sampler, relevant, inflation, targets, prefer_probability)
        if pos is None:
            return None
        binding[name] = pos.name
    args = tuple(binding[p.name] for p in action.parameters)
    specs = continuous_specs(sampler.world, action_name)
    return Step(action_name, args, sample_continuous(rng, specs))


def has_bindings(
    kb: KnowledgeBase,
    action_name: str,
    relevant: Sequence[str],
    state: frozenset[Atom],
    vocabulary: SceneVocabulary,
) -> bool:
    """True if `sample_action` could bind `action_name`'s object parameters at all (so
    sampling never draws an action that is bound to fail, like moving a part where none is)."""
    action = kb.domain.action(action_name)
    return bool(_binding_options(kb, action, {}, relevant, state, vocabulary))


def _free_positions(
    kb: KnowledgeBase, action: Action, fixed: Mapping[str, str], vocabulary: SceneVocabulary
) -> tuple[str, ...]:
    """`action`'s position parameters that `fixed` does not bind (sampled, not enumerated)."""
    return tuple(
        p.name
        for p in action.parameters
        if p.name not in fixed and vocabulary.is_position_type(kb.domain, p.type)
    )


def _binding_options(
    kb: KnowledgeBase,
    action: Action,
    fixed: Mapping[str, str],
    relevant: Sequence[str],
    state: frozenset[Atom],
    vocabulary: SceneVocabulary,
) -> tuple[dict[str, str], ...]:
    """The memoised bindings of `action`'s object parameters in `state` (`candidate_bindings`
    with `now` = `state`), free positions left out."""
    static = static_predicates(kb.domain)
    return _options(
        kb,
        action,
        tuple(sorted(fixed.items())),
        tuple(sorted(set(relevant))),
        frozenset(a for a in state if a.predicate in static),
        _free_positions(kb, action, fixed, vocabulary),
        state,
    )


def _blocked(action: Action, binding: Mapping[str, str], state: frozenset[Atom]) -> bool:
    for lit in action.preconditions:
        if lit.positive or lit.atom.predicate == "=":
            continue
        if all(a in binding for a in lit.atom.args) and lit.atom.substitute(binding) in state:
            return True
    return False


@functools.lru_cache(maxsize=4096)
def _options(
    kb: KnowledgeBase,
    action: Action,
    fixed: tuple[tuple[str, str], ...],
    relevant: tuple[str, ...],
    static_state: frozenset[Atom],
    skip: tuple[str, ...] = (),
    now: frozenset[Atom] | None = None,
) -> tuple[dict[str, str], ...]:
    """Memoised `candidate_bindings` (sampling asks the same question thousands of times)."""
    out = []
    for b in candidate_bindings(kb, action, dict(fixed), relevant, static_state, skip, now):
        out.append(b)
        if len(out) >= _MAX_BINDINGS:
            break
    return tuple(out)


def dedup_key(kb: KnowledgeBase, steps: Sequence[Step]) -> tuple[object, ...] | None:
    """A key identifying a sample, or None if it has positions or continuous values (such
    samples are never equal, so deduplication does not apply)."""
    for s in steps:
        if s.continuous or any(a in kb.position_index or a.startswith("sample-") for a in s.args):
            return None
    return tuple(s.pddl for s in steps)
