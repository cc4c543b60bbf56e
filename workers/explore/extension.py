"""Extension of the domain: new meta-actions from a successful sequence, or adapted old ones.

Following the paper (Section IV, Fig. 4) and the authors' extender:
- side effects found by precondition discovery are assigned to the key action they precede;
  a key action with side effects becomes a meta-action whose effects are those side effects,
  and the next meta-action gets them as preconditions (chaining);
- in case C1 the last key action becomes a meta-action whose effects include the goal;
- every object in a new meta-action's literals becomes a parameter with a new sub-type of the
  object's first type, which the object is given in addition to its others; all meta-actions
  of one extension share these types, so they generalize together;
- positions stay of type `position`, are made permanent, and the meta-action records the
  parameterization it was verified with;
- names are deterministic: `<first step>-<first effect predicate>-<extension number>`.
"""

from __future__ import annotations

import logging
import re
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, replace

from domains_store.model import (
    Action,
    Atom,
    Domain,
    HiddenValue,
    KnowledgeBase,
    Literal,
    MetaAction,
    MetaStep,
    Param,
    PositionConflict,
    TypeDef,
    UniversalDelete,
)
from scenarios.vocabulary import SceneVocabulary
from workers.explore.completion import Completion
from workers.explore.context import ExplorationContext
from workers.explore.discovery import Candidate
from workers.explore.lifting import (
    Contradiction,
    check_action,
    consistent_steps,
    net_effects,
    regress,
    touches,
    universal_effects,
)
from workers.explore.observation import observe_state
from workers.explore.positions import PositionPool
from workers.explore.step import Step

log = logging.getLogger(__name__)

_EXTENSION = re.compile(r"^extension (\d+)")
_POSITION_NUMBER = re.compile(r"^pos-(\d+)-")


class ExtensionRejected(ValueError):
    """What was found cannot be stored as knowledge; the message says why."""


@dataclass(frozen=True)
class Extension:
    """The outcome of extending: the new knowledge and what changed."""

    kb: KnowledgeBase
    new_actions: tuple[str, ...]
    changed_actions: tuple[str, ...]


def next_extension_number(kb: KnowledgeBase) -> int:
    """1 + the highest extension number in the KB: of its meta-actions' descriptions and of
    its learned positions' names (a generalization adds positions but no meta-action)."""
    numbers = [0]
    for m in kb.domain.meta_actions:
        match = _EXTENSION.match(m.description)
        if match:
            numbers.append(int(match.group(1)))
    for p in kb.positions:
        match = _POSITION_NUMBER.match(p.name)
        if match:
            numbers.append(int(match.group(1)))
    return max(numbers) + 1


def make_positions_permanent(
    positions: PositionPool, kb: KnowledgeBase, steps: Sequence[Step], number: int
) -> tuple[KnowledgeBase, list[Step]]:
    """Give the temporary positions used by `steps` permanent names (`pos-<n>-<k>`, never one
    the KB already has: learned positions do not move), add them to the KB as objects of the
    position type, and return the renamed steps."""
    renamed: dict[str, str] = {}
    for s in steps:
        for a in s.args:
            if a in positions and a not in renamed:
                renamed[a] = kb.fresh_position_name(
                    f"pos-{number}-{len(renamed) + 1}", renamed.values()
                )
    for old, new in renamed.items():
        p = positions.get(old)
        assert p is not None
        kb = kb.with_position(replace(p, name=new)).with_object_types(
            new, [positions.position_type]
        )
    out = [Step(s.action, tuple(renamed.get(a, a) for a in s.args), s.continuous) for s in steps]
    return kb, out


def _first_type(kb: KnowledgeBase, obj: str) -> str:
    for name, types in kb.all_objects():
        if name == obj:
            return types[0]
    raise KeyError(f"unknown object {obj}")


def _unique(lits: Iterable[Literal]) -> list[Literal]:
    seen: set[Literal] = set()
    out = []
    for lit in lits:
        if lit not in seen:
            seen.add(lit)
            out.append(lit)
    return out


@dataclass(frozen=True)
class _Model:
    """What a new meta-action claims over ground objects: its preconditions, its effects, those
    effects not checked on execution, and the steps' universal deletes."""

    pre: list[Literal]
    effects: list[Literal]
    unchecked: list[Literal]
    universal: list[UniversalDelete]


def create_meta_action(
    kb: KnowledgeBase,
    steps: Sequence[Step],
    goals: Sequence[Literal],
    meta_pre: Sequence[Literal],
    number: int,
    learned_in: frozenset[Atom],
    observed: Mapping[int, Sequence[Literal]] | None = None,
    volatile: Sequence[str] = (),
    *,
    vocabulary: SceneVocabulary,
) -> tuple[KnowledgeBase, str]:
    """A new meta-action running `steps` (consistent with the model: see
    `lifting.consistent_steps`), with effects `goals` plus the steps' net change and
    preconditions regressed through the steps plus `meta_pre`; returns the KB with it (and with
    the new sub-types given to the objects) and its name.

    Parameters are the objects its literals mention (domain constants stay constants, except
    positions, which are of `vocabulary`'s position type); `learned_in` is the model's state
    before the steps, where the action must be
    applicable. Raises ExtensionRejected if the steps contradict themselves or the action could
    never apply."""
    domain = kb.domain
    model = _ground_model(kb, steps, goals, meta_pre, observed, volatile)
    objects = _parameter_objects(kb, model, vocabulary)
    params, new_types, binding = _parameters(kb, objects, number, vocabulary)

    def lift(lit: Literal) -> Literal:
        return lit.substitute(binding)

    name = _fresh_name(domain, steps, model.effects, number)
    action = Action(
        name,
        tuple(params),
        tuple(lift(p) for p in model.pre),
        tuple(lift(e) for e in model.effects),
        tuple(lift(u) for u in model.unchecked),
        universal_deletes=tuple(
            lift_universal(u, binding, {p.name for p in params}) for u in model.universal
        ),
    )
    has_position = any(p.type == vocabulary.position_type for p in params)
    parameterizations = (tuple(sorted((v, o) for o, v in binding.items())),) if has_position else ()
    meta = MetaAction(
        action,
        _meta_steps(kb, steps, binding),
        parameterizations=parameterizations,
        description=f"extension {number}: learned for {' '.join(str(g) for g in goals)}",
    )
    new_domain = domain.with_types(new_types).with_meta_action(meta)
    kb = replace(kb, domain=new_domain)
    for obj in objects:
        t = next(p.type for p in params if p.name == binding[obj])
        if t != vocabulary.position_type:
            kb = kb.with_object_types(obj, [t])
    why = check_action(kb, action, objects, learned_in, ignore=volatile)
    if why is not None:
        raise ExtensionRejected(why)
    return kb, name


def _ground_model(
    kb: KnowledgeBase,
    steps: Sequence[Step],
    goals: Sequence[Literal],
    meta_pre: Sequence[Literal],
    observed: Mapping[int, Sequence[Literal]] | None,
    volatile: Sequence[str],
) -> _Model:
    """The ground model of `steps` (see `create_meta_action`): preconditions regressed through
    them plus `meta_pre`, none a goal; effects `goals` plus the net change not contradicting
    them. Raises ExtensionRejected if the steps contradict themselves."""
    try:
        regressed = regress(kb, steps, observed, volatile)
    except Contradiction as exc:
        raise ExtensionRejected(str(exc)) from None
    pre = _unique([*regressed, *meta_pre])
    pre = [p for p in pre if p not in goals]
    universal = universal_effects(kb, steps)
    net, unchecked_net = net_effects(touches(kb, steps, observed), pre, universal)
    effects = _unique([*goals, *(e for e in net if e.negate() not in goals)])
    unchecked = [u for u in unchecked_net if u in effects]
    return _Model(pre, effects, unchecked, universal)


def _parameter_objects(kb: KnowledgeBase, model: _Model, vocabulary: SceneVocabulary) -> list[str]:
    """The objects `model`'s literals and universal deletes' fixed terms mention, in order of
    first mention: the new action's parameters (a domain constant stays a constant unless it
    is a position)."""
    domain = kb.domain
    constants = {c for c, _ in domain.constants}
    objects: list[str] = []
    fixed_terms = [
        Atom(u.atom.predicate, tuple(a for a in u.atom.args if a not in u.variable_names))
        for u in model.universal
    ]
    for atom in (*(lit.atom for lit in (*model.pre, *model.effects)), *fixed_terms):
        for a in atom.args:
            if a in objects:
                continue
            if a in constants and not vocabulary.is_position_type(domain, _first_type(kb, a)):
                continue  # the robot, a grasp id: the same in every use of the action
            objects.append(a)
    return objects


def _parameters(
    kb: KnowledgeBase, objects: Sequence[str], number: int, vocabulary: SceneVocabulary
) -> tuple[list[Param], list[TypeDef], dict[str, str]]:
    """(parameters, new types, object -> variable): a parameter `?obj` per object, of the
    position type for a position, else of a new sub-type `<first type>-<obj>-<number>` of the
    object's first type."""
    params: list[Param] = []
    new_types: list[TypeDef] = []
    binding: dict[str, str] = {}
    for obj in objects:
        var = f"?{obj}"
        binding[obj] = var
        first = _first_type(kb, obj)
        if vocabulary.is_position_type(kb.domain, first) or obj in kb.position_index:
            params.append(Param(var, vocabulary.position_type))
            continue
        tname = f"{first}-{obj}-{number}"
        new_types.append(TypeDef(tname, first))
        params.append(Param(var, tname))
    return params, new_types, binding


def _fresh_name(
    domain: Domain, steps: Sequence[Step], effects: Sequence[Literal], number: int
) -> str:
    """`<first step>-<first effect predicate>-<number>`, with `-k` added if `domain` has an
    action of that name."""
    first_pred = next((e.atom.predicate for e in effects), "effect")
    base = f"{steps[0].action}-{first_pred}-{number}"
    name, k = base, 1
    while domain.has_action(name):
        k += 1
        name = f"{base}-{k}"
    return name


def _meta_steps(
    kb: KnowledgeBase, steps: Sequence[Step], binding: Mapping[str, str]
) -> tuple[MetaStep, ...]:
    """`steps` as a meta-action's steps: each argument bound to the new action's variable
    where `binding` has it, else kept as a hidden value, with the step's continuous values."""
    meta_steps = []
    for s in steps:
        sub = kb.domain.action(s.action)
        bindings: list[tuple[str, str]] = []
        hidden: list[tuple[str, HiddenValue]] = []
        for p, v in zip(sub.parameters, s.args, strict=True):
            if v in binding:
                bindings.append((p.name, binding[v]))
            else:
                hidden.append((p.name, v))
        hidden.extend(s.continuous)
        meta_steps.append(MetaStep(s.action, tuple(bindings), tuple(hidden)))
    return tuple(meta_steps)


def lift_universal(
    u: UniversalDelete, binding: Mapping[str, str], taken: Iterable[str]
) -> UniversalDelete:
    """A step's universal delete (ground but for its own variables) over a new action's
    parameters: objects in `binding` become their variables, and its own variables are renamed
    where they would clash with a parameter in `taken`."""
    used = set(taken)
    rename: dict[str, str] = {}
    for v in u.variables:
        name, k = v.name, 1
        while name in used:
            k += 1
            name = f"{v.name}-{k}"
        used.add(name)
        rename[v.name] = name
    terms = tuple(rename.get(a) or binding.get(a, a) for a in u.atom.args)
    variables = tuple(Param(rename[v.name], v.type) for v in u.variables)
    return UniversalDelete(variables, Atom.trusted(u.atom.predicate, terms))


def generalize_action(
    kb: KnowledgeBase, step: Step, vocabulary: SceneVocabulary, extra_pre: Sequence[Literal] = ()
) -> KnowledgeBase:
    """Adapt existing action `step.action` to what just worked: the objects it was applied to
    get its parameter types, the binding is recorded as a verified parameterization if the
    action has recorded ones or position parameters, and `extra_pre` (ground literals over its
    arguments) become preconditions."""
    domain = kb.domain
    action = domain.action(step.action)
    binding = action.binding(step.args)
    for p in action.parameters:
        obj = binding[p.name]
        if vocabulary.is_position_type(domain, p.type):
            continue
        if not kb.fits(obj, p.type):
            kb = kb.with_object_types(obj, [p.type])
    inverse = {v: k for k, v in binding.items()}
    lifted = [
        lit.substitute(inverse) for lit in extra_pre if all(a in inverse for a in lit.atom.args)
    ]
    new_pre = _unique([*action.preconditions, *lifted])
    new_action = replace(action, preconditions=tuple(new_pre))
    meta = domain.meta_action(step.action)
    if meta is not None:
        params = meta.parameterizations
        has_position = any(vocabulary.is_position_type(domain, p.type) for p in action.parameters)
        if has_position or params:
            record = tuple(sorted(binding.items()))
            if record not in params:
                params = (*params, record)
        new_meta = replace(meta, action=new_action, parameterizations=params)
        return replace(kb, domain=domain.with_meta_action(new_meta))
    if new_action != action:
        actions = tuple(new_action if a.name == action.name else a for a in domain.actions)
        return replace(kb, domain=replace(domain, actions=actions))
    return kb


def _owner(index: int, keys: Sequence[int]) -> int | None:
    """The key action a side effect seen after main step `index` belongs to: the first at or
    after it (None if it comes after the last)."""
    return next((j for j, k in enumerate(keys) if index <= k), None)


def assign_candidates(candidates: Sequence[Candidate], keys: Sequence[int]) -> list[list[Literal]]:
    """Side effects per key action: a candidate belongs to the first key action at or after
    it (the fill before the first key action belongs to the first)."""
    out: list[list[Literal]] = [[] for _ in keys]
    for c in candidates:
        j = _owner(c.index, keys)
        if j is not None:
            out[j].append(c.literal)
    return out


def fill_candidates(candidates: Sequence[Candidate], keys: Sequence[int]) -> list[list[Literal]]:
    """Per key action, the side effects (of those `assign_candidates` gives it) seen in the fill
    before it, not after the key action itself."""
    out: list[list[Literal]] = [[] for _ in keys]
    for c in candidates:
        j = _owner(c.index, keys)
        if j is not None and c.index < keys[j]:
            out[j].append(c.literal)
    return out


@dataclass(frozen=True)
class _Parts:
    """A consistent sequence cut at its key actions: the main steps (after the `n_pre` steps
    that set the scene), their side effects seen after each main step, the model states
    along the whole sequence, and per key action the side effects it claims from the fill
    before it."""

    main: list[Step]
    main_observed: dict[int, list[Literal]]
    states: Sequence[frozenset[Atom]]
    n_pre: int
    keys: Sequence[int]
    early: list[list[Literal]]

    def part(
        self, j0: int, j1: int
    ) -> tuple[list[Step], dict[int, list[Literal]], frozenset[Atom]]:
        """Key actions j0..j1 with the fill between them, their side effects (at -1: those the
        part claims from the fill before it) and the model state before them."""
        a, b = self.keys[j0], self.keys[j1]
        sub_observed = {i - a: v for i, v in self.main_observed.items() if a <= i <= b}
        if self.early[j0]:
            sub_observed[-1] = self.early[j0]
        return list(self.main[a : b + 1]), sub_observed, self.states[self.n_pre + a]


def extend_knowledge(
    ctx: ExplorationContext,
    kb: KnowledgeBase,
    completion: Completion,
    candidates: Sequence[Candidate],
    observed_objects: Sequence[str],
    create_final: bool,
    whole: bool = False,
) -> Extension:
    """ExtendSymbolicDescription for `ctx.goal`: new meta-actions for key actions with side
    effects and, if `create_final` (case C1), for the last key action with the goal as effect;
    otherwise the last key action's existing action is generalized with the chained side
    effects. With `whole` (and `create_final`), one meta-action from the first key action to
    the last instead: less general, but the planner cannot recombine its parts with other
    knowledge where the model of a part is too weak.

    The sequence is made consistent with the model from the initial state as the robot sees it
    (the `observed_objects` and those the steps use, without the volatile predicates of
    `ctx.config`) before it is lifted. Raises ExtensionRejected if a new action would be
    unusable."""
    volatile = ctx.config.vocabulary.volatile_predicates
    number = next_extension_number(kb)
    kb, steps = make_positions_permanent(ctx.positions, kb, completion.steps, number)
    start_state = initial_view(ctx, kb, steps, observed_objects, volatile)
    n_pre = len(completion.pre)
    rename = {
        old: new
        for s_old, s_new in zip(completion.steps, steps, strict=True)
        for old, new in zip(s_old.args, s_new.args, strict=True)
        if old != new
    }

    def renamed(lits: Sequence[Literal]) -> list[Literal]:
        return [lit.substitute(rename) for lit in lits]

    # Side effects seen after step i of the whole sequence (index -1 of a candidate: the fill).
    observed: dict[int, list[Literal]] = {}
    for c in candidates:
        at = n_pre - 1 if c.index < 0 else n_pre + c.index
        if at >= 0:
            observed.setdefault(at, []).extend(renamed([c.literal]))
    start = start_state
    if n_pre == 0 and -1 in {c.index for c in candidates}:
        start = frozenset(_after(start, renamed([c.literal for c in candidates if c.index < 0])))
    # Only where the robot sets off from is rebound, so even a goal entity may be replaced
    # there (the robot was observed near container2, but the model has it at the lid).
    steps, states = consistent_steps(kb, steps, start, observed)
    main = steps[n_pre:]
    # A side effect seen in the fill before key action j (grasping the lid frees the cube
    # under it) belongs to the meta-action that begins with key action j: it claims it, so
    # its later steps do not need it as a precondition that no action could ever achieve.
    parts = _Parts(
        main,
        {i - n_pre: v for i, v in observed.items() if i >= n_pre},
        states,
        n_pre,
        completion.keys,
        [renamed(lits) for lits in fill_candidates(candidates, completion.keys)],
    )
    side = [renamed(lits) for lits in assign_candidates(candidates, completion.keys)]
    return _lift_parts(ctx, kb, parts, side, number, create_final, whole)


def _lift_parts(
    ctx: ExplorationContext,
    kb: KnowledgeBase,
    parts: _Parts,
    side: Sequence[list[Literal]],
    number: int,
    create_final: bool,
    whole: bool,
) -> Extension:
    """`kb` extended along `parts`: unless `whole`, a meta-action ending at each key action
    with side effects `side[j]` (its effects, the next one's preconditions); then for the last
    key action, a meta-action with the goal as effect if `create_final`, else its existing
    action generalized. Raises ExtensionRejected if a new action would be unusable."""
    volatile = ctx.config.vocabulary.volatile_predicates
    new_actions: list[str] = []
    changed: list[str] = []
    prev_side: list[Literal] = []
    first = 0
    last = len(parts.keys) - 1

    def new_meta(j: int, effects: list[Literal]) -> str:
        """After: `kb` has a new meta-action for key actions `first`..`j` with `effects`."""
        nonlocal kb
        sub, sub_obs, learned_in = parts.part(first, j)
        kb, name = create_meta_action(
            kb,
            sub,
            effects,
            prev_side,
            number,
            learned_in,
            sub_obs,
            volatile,
            vocabulary=ctx.config.vocabulary,
        )
        new_actions.append(name)
        return name

    for j, k in enumerate(parts.keys):
        if j < last:
            if side[j] and not whole:
                new_meta(j, side[j])
                prev_side = side[j]
                first = j + 1
            continue
        if create_final:
            new_meta(j, list(ctx.goal))
        else:
            kb = generalize_action(kb, parts.main[k], ctx.config.vocabulary, prev_side)
            changed.append(parts.main[k].action)
    return Extension(kb, tuple(new_actions), tuple(changed))


def extend_c1(
    ctx: ExplorationContext,
    completion: Completion,
    candidates: Sequence[Candidate],
    observed_objects: Sequence[str],
) -> tuple[Extension, tuple[KnowledgeBase, ...]]:
    """Case C1's extension of `ctx.kb` (new meta-actions, the last with the goal as effect;
    see `extend_knowledge`) and the alternatives to it: with several key actions, the whole
    sequence as one meta-action, if that differs. Raises what `extend_knowledge` raises."""
    ext = extend_knowledge(ctx, ctx.kb, completion, candidates, observed_objects, create_final=True)
    alternatives: tuple[KnowledgeBase, ...] = ()
    if len(completion.keys) > 1:
        # If the chained meta-actions do not verify (the planner combines a part with other
        # knowledge where the part's model is too weak), the whole sequence as one
        # meta-action is tried.
        whole = alternative_extension(ctx, completion, candidates, observed_objects, True)
        if whole is not None and whole != ext.kb:
            alternatives = (whole,)
    return ext, alternatives


def alternative_extension(
    ctx: ExplorationContext,
    completion: Completion,
    candidates: Sequence[Candidate],
    observed_objects: Sequence[str],
    whole: bool,
) -> KnowledgeBase | None:
    """`ctx.kb` extended with new meta-actions ending in the goal (`whole`: one for the whole
    sequence), as an alternative candidate; None if the extension is rejected."""
    try:
        return extend_knowledge(
            ctx, ctx.kb, completion, candidates, observed_objects, create_final=True, whole=whole
        ).kb
    except (ExtensionRejected, PositionConflict) as exc:
        log.info("no alternative extension (whole=%s): %s", whole, exc)
        return None


def initial_view(
    ctx: ExplorationContext,
    kb: KnowledgeBase,
    steps: Sequence[Step],
    observed: Sequence[str],
    volatile: Sequence[str],
) -> frozenset[Atom]:
    """What the robot observes in the initial state of the `observed` objects and those
    `steps` use, volatile predicates left out (the world is left in that state)."""
    ctx.world.restore(ctx.initial_state)
    objects = set(observed) | {a for s in steps for a in s.args}
    known = set(kb.object_types) | {c for c, _ in kb.domain.constants}
    return observe_state(ctx.world, kb, sorted(objects & known), volatile)


def _after(state: frozenset[Atom], lits: Sequence[Literal]) -> set[Atom]:
    out = set(state)
    for lit in lits:
        if lit.positive:
            out.add(lit.atom)
        else:
            out.discard(lit.atom)
    return out
