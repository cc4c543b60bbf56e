"""The knowledge model: types, predicates, literals, actions, meta-actions, objects, positions.

Everything is a small frozen dataclass so that a knowledge base can be hashed, shared between
threads and versioned without defensive copies. Collections are tuples; "changing" a knowledge
base means building a new one with `dataclasses.replace` or the `with_*` helpers.
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Iterable, Iterator, Mapping
from dataclasses import dataclass, replace

from domains_store.names import check_name, check_variable, is_variable

ROOT_TYPE = "object"

#: A hidden value of a meta-action step: an object or position name, a number, or a vector.
HiddenValue = str | float | tuple[float, ...]


def _cached_hash(obj: object) -> int:
    """The hash of a frozen dataclass's compared fields, computed once per instance (domains
    and knowledge bases key many caches; hashing one walks every action)."""
    d = obj.__dict__
    h = d.get("_hash_cache")
    if h is None:
        h = hash(tuple(getattr(obj, f.name) for f in dataclasses.fields(obj) if f.compare))  # type: ignore[arg-type]
        object.__setattr__(obj, "_hash_cache", h)
    return int(h)


def _state_without_hash(obj: object) -> dict[str, object]:
    """Pickled state without the cached hash (string hashes differ between processes)."""
    return {k: v for k, v in obj.__dict__.items() if k != "_hash_cache"}


@dataclass(frozen=True, order=True)
class TypeDef:
    """A type and its parent (`object` for top-level types)."""

    name: str
    parent: str = ROOT_TYPE

    def __post_init__(self) -> None:
        check_name(self.name, "type name")
        check_name(self.parent, "parent type name")


@dataclass(frozen=True, order=True)
class Param:
    """A typed parameter `?name - type` of a predicate or an action."""

    name: str
    type: str = ROOT_TYPE

    def __post_init__(self) -> None:
        check_variable(self.name, "parameter name")
        check_name(self.type, "parameter type")

    def __str__(self) -> str:
        return f"{self.name} - {self.type}"


@dataclass(frozen=True, order=True)
class Atom:
    """A predicate applied to terms; a term is an object name or a variable `?x`.

    The predicate `=` is equality, as in PDDL's `:equality` requirement.
    """

    predicate: str
    args: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        if self.predicate != "=":
            check_name(self.predicate, "predicate name")
        for term in self.args:
            if is_variable(term):
                check_variable(term, "variable")
            else:
                check_name(term, "object name")

    def __str__(self) -> str:
        return "(" + " ".join((self.predicate, *self.args)) + ")"

    @staticmethod
    def trusted(predicate: str, args: tuple[str, ...]) -> Atom:
        """An atom from names already checked (grounding builds thousands of them)."""
        atom = object.__new__(Atom)
        object.__setattr__(atom, "predicate", predicate)
        object.__setattr__(atom, "args", args)
        return atom

    @property
    def is_ground(self) -> bool:
        """True if no argument is a variable."""
        return not any(is_variable(a) for a in self.args)

    def substitute(self, binding: Mapping[str, str]) -> Atom:
        """The atom with every variable in `binding` replaced; other terms are kept.

        Values must be names the model already holds (they are not checked again)."""
        return Atom.trusted(self.predicate, tuple(binding.get(a, a) for a in self.args))


@dataclass(frozen=True, order=True)
class Literal:
    """An atom or its negation."""

    atom: Atom
    positive: bool = True

    def __str__(self) -> str:
        return str(self.atom) if self.positive else f"(not {self.atom})"

    def negate(self) -> Literal:
        """The complementary literal."""
        return Literal(self.atom, not self.positive)

    def substitute(self, binding: Mapping[str, str]) -> Literal:
        """The literal with its atom's variables replaced per `binding`."""
        return Literal(self.atom.substitute(binding), self.positive)

    def holds_in(self, state: frozenset[Atom] | set[Atom]) -> bool:
        """Closed-world truth of a ground literal in `state` (equality is syntactic)."""
        if self.atom.predicate == "=":
            return (self.atom.args[0] == self.atom.args[1]) == self.positive
        return (self.atom in state) == self.positive


def pos(predicate: str, *args: str) -> Literal:
    """Shorthand for a positive literal."""
    return Literal(Atom(predicate, tuple(args)), True)


def neg(predicate: str, *args: str) -> Literal:
    """Shorthand for a negative literal."""
    return Literal(Atom(predicate, tuple(args)), False)


@dataclass(frozen=True, order=True)
class Predicate:
    """A predicate symbol with typed parameters."""

    name: str
    params: tuple[Param, ...] = ()

    def __post_init__(self) -> None:
        check_name(self.name, "predicate name")

    @property
    def arity(self) -> int:
        return len(self.params)

    def __str__(self) -> str:
        inner = " ".join(str(p) for p in self.params)
        return f"({self.name}{' ' + inner if inner else ''})"


@dataclass(frozen=True, order=True)
class Cost:
    """What an action adds to `total-cost`: a constant, or the value the problem gives a
    static function of the action's terms (`(increase (total-cost) (road-length ?a ?b))`)."""

    constant: int = 0
    function: str = ""
    args: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        if self.function:
            check_name(self.function, "function name")
        elif self.args:
            raise ValueError("a constant cost takes no arguments")
        if self.constant < 0:
            raise ValueError(f"negative action cost {self.constant}")

    def __str__(self) -> str:
        if self.function:
            return "(" + " ".join((self.function, *self.args)) + ")"
        return str(self.constant)


@dataclass(frozen=True, order=True)
class UniversalDelete:
    """`(forall (?v - t ...) (not atom))`: after the action the atom is false for every value
    of its variables (a navigation ends being in reach of anything: `(forall (?x - navgoal)
    (not (in-reach ?x ?rob)))`).

    The fragment's universal effects delete, with no condition, and each variable ranges over
    the type of the predicate's parameter it fills or a wider one, so "every atom of the
    predicate that matches the fixed terms" is exactly what is deleted (`matches`): applying it
    needs no list of objects. Execution does not verify it (the world may still have a fact
    the model forgets; the model is then the weaker, never the stronger)."""

    variables: tuple[Param, ...]
    atom: Atom

    def __post_init__(self) -> None:
        names = [v.name for v in self.variables]
        if not names or len(set(names)) != len(names):
            raise ValueError(f"universal effect on {self.atom}: its variables must be distinct")
        if not set(names) <= set(self.atom.args):
            raise ValueError(f"universal effect on {self.atom}: a variable it does not use")

    def __str__(self) -> str:
        inner = " ".join(str(v) for v in self.variables)
        return f"(forall ({inner}) (not {self.atom}))"

    @property
    def variable_names(self) -> frozenset[str]:
        return frozenset(v.name for v in self.variables)

    def substitute(self, binding: Mapping[str, str]) -> UniversalDelete:
        """The effect with the action's parameters in `binding` replaced (its own variables
        are never in a binding: they are distinct from the action's parameters)."""
        own = self.variable_names
        free = {k: v for k, v in binding.items() if k not in own}
        return UniversalDelete(self.variables, self.atom.substitute(free))

    def matches(self, atom: Atom) -> bool:
        """True if `atom` is one this effect deletes: the same predicate, the fixed terms
        equal, each variable taking one value wherever it occurs."""
        return matches_pattern(self.atom, self.variable_names, atom)


def matches_pattern(pattern: Atom, variables: frozenset[str], atom: Atom) -> bool:
    """True if `atom` is `pattern` with its `variables` replaced by names (one name per
    variable, wherever it occurs); terms that are not in `variables` must be equal."""
    if pattern.predicate != atom.predicate or len(pattern.args) != len(atom.args):
        return False
    seen: dict[str, str] = {}
    for term, value in zip(pattern.args, atom.args, strict=True):
        if term in variables:
            if seen.setdefault(term, value) != value:
                return False
        elif term != value:
            return False
    return True


@dataclass(frozen=True)
class Action:
    """An action schema with typed parameters, literal preconditions and effects, and
    universal deletes (`UniversalDelete`).

    `unchecked_effects` are effects that execution does not verify in the world (the
    navigation actions' deletions of where the robot was, which the world cannot observe).
    `cost` is what the action adds to `total-cost` (None: no cost effect, which counts 0
    under a cost metric and 1 without one, as in Fast Downward).
    """

    def __hash__(self) -> int:
        return _cached_hash(self)

    def __getstate__(self) -> dict[str, object]:
        return _state_without_hash(self)

    name: str
    parameters: tuple[Param, ...] = ()
    preconditions: tuple[Literal, ...] = ()
    effects: tuple[Literal, ...] = ()
    unchecked_effects: tuple[Literal, ...] = ()
    cost: Cost | None = None
    universal_deletes: tuple[UniversalDelete, ...] = ()

    def __post_init__(self) -> None:
        check_name(self.name, "action name")
        names = [p.name for p in self.parameters]
        if len(set(names)) != len(names):
            raise ValueError(f"action {self.name}: duplicate parameter names {names}")
        known = set(names)
        for lit in (*self.preconditions, *self.effects, *self.unchecked_effects):
            for term in lit.atom.args:
                if is_variable(term) and term not in known:
                    raise ValueError(f"action {self.name}: {lit} uses undeclared {term}")
        for u in self.universal_deletes:
            if u.variable_names & known:
                raise ValueError(f"action {self.name}: {u} reuses a parameter name")
            for term in u.atom.args:
                if is_variable(term) and term not in known and term not in u.variable_names:
                    raise ValueError(f"action {self.name}: {u} uses undeclared {term}")
        for term in self.cost.args if self.cost else ():
            if is_variable(term) and term not in known:
                raise ValueError(f"action {self.name}: cost {self.cost} uses undeclared {term}")

    @property
    def changed_predicates(self) -> frozenset[str]:
        """The predicates the action's effects (universal deletes included) change."""
        out = {lit.atom.predicate for lit in self.effects}
        out.update(u.atom.predicate for u in self.universal_deletes)
        return frozenset(out)

    def binding(self, args: Iterable[str]) -> dict[str, str]:
        """Map parameter names to `args`; raise ValueError on a wrong count."""
        values = tuple(args)
        if len(values) != len(self.parameters):
            raise ValueError(
                f"action {self.name} takes {len(self.parameters)} arguments, got {len(values)}"
            )
        return {p.name: v for p, v in zip(self.parameters, values, strict=True)}

    def ground(self, args: tuple[str, ...]) -> GroundAction:
        """The action instantiated with `args` (memoised)."""
        return _ground_action(self, tuple(args))

    def __str__(self) -> str:
        return self.name


@dataclass(frozen=True)
class GroundAction:
    """An action instantiated with objects: ground preconditions and effects."""

    name: str
    args: tuple[str, ...]
    preconditions: tuple[Literal, ...]
    effects: tuple[Literal, ...]
    unchecked_effects: tuple[Literal, ...] = ()
    #: universal deletes with the action's parameters filled in (their own variables remain)
    universal_deletes: tuple[UniversalDelete, ...] = ()

    def __str__(self) -> str:
        return "(" + " ".join((self.name, *self.args)) + ")"

    def wipes(self, atom: Atom) -> bool:
        """True if one of the universal deletes deletes `atom`."""
        return any(u.matches(atom) for u in self.universal_deletes)

    def applicable(self, state: frozenset[Atom] | set[Atom]) -> bool:
        """True if every precondition holds in `state` (closed world)."""
        return all(lit.holds_in(state) for lit in self.preconditions)

    def unmet(self, state: frozenset[Atom] | set[Atom]) -> tuple[Literal, ...]:
        """The preconditions that do not hold in `state`, in declaration order."""
        return tuple(lit for lit in self.preconditions if not lit.holds_in(state))

    def apply(self, state: frozenset[Atom]) -> frozenset[Atom]:
        """The successor state: deletes first (the literal ones and every atom a universal
        delete matches), then adds, so an atom both deleted and added by the action is true
        afterwards (PDDL semantics)."""
        deletes = {lit.atom for lit in self.effects if not lit.positive}
        if self.universal_deletes:
            deletes.update(a for a in state if self.wipes(a))
        adds = {lit.atom for lit in self.effects if lit.positive}
        return frozenset((state - deletes) | adds)


@functools.lru_cache(maxsize=65536)
def _ground_action(action: Action, args: tuple[str, ...]) -> GroundAction:
    binding = action.binding(args)
    return GroundAction(
        name=action.name,
        args=args,
        preconditions=tuple(lit.substitute(binding) for lit in action.preconditions),
        effects=tuple(lit.substitute(binding) for lit in action.effects),
        unchecked_effects=tuple(lit.substitute(binding) for lit in action.unchecked_effects),
        universal_deletes=tuple(u.substitute(binding) for u in action.universal_deletes),
    )


@dataclass(frozen=True)
class MetaStep:
    """One basic action inside a meta-action.

    `bindings` maps the sub-action's parameter names to the meta-action's parameters; `hidden`
    fixes the remaining sub-action parameters to values found during exploration (objects,
    positions, or numbers such as a move distance) that the planner never sees.
    """

    action: str
    bindings: tuple[tuple[str, str], ...] = ()
    hidden: tuple[tuple[str, HiddenValue], ...] = ()

    def __post_init__(self) -> None:
        check_name(self.action, "step action name")
        for sub, meta in self.bindings:
            check_variable(sub, "sub-action parameter")
            check_variable(meta, "meta-action parameter")
        for sub, _ in self.hidden:
            check_variable(sub, "sub-action parameter")

    def arguments(self, sub_action: Action, meta_binding: Mapping[str, str]) -> dict[str, object]:
        """Concrete values for every parameter of `sub_action` given the meta binding.

        Bindings take precedence over hidden values (the reference code had it the other way
        round, which let stale hidden values override what the planner chose).
        """
        bound = dict(self.bindings)
        hidden = dict(self.hidden)
        out: dict[str, object] = {}
        for p in sub_action.parameters:
            if p.name in bound:
                out[p.name] = meta_binding[bound[p.name]]
            elif p.name in hidden:
                out[p.name] = hidden[p.name]
            else:
                raise ValueError(f"step {self.action}: parameter {p.name} has no value")
        return out


@dataclass(frozen=True)
class MetaAction:
    """An action whose execution is a sequence of basic actions.

    `parameterizations` lists verified bindings of the position parameters: when non-empty, the
    planner may only use the action with one of these bindings for those parameters, because a
    learned position is only known to work with the objects it was learned with.
    """

    action: Action
    steps: tuple[MetaStep, ...]
    parameterizations: tuple[tuple[tuple[str, str], ...], ...] = ()
    description: str = ""

    @property
    def name(self) -> str:
        return self.action.name

    def __post_init__(self) -> None:
        if not self.steps:
            raise ValueError(f"meta-action {self.action.name} has no steps")
        params = {p.name for p in self.action.parameters}
        for step in self.steps:
            for _, meta in step.bindings:
                if meta not in params:
                    raise ValueError(f"meta-action {self.action.name}: unknown parameter {meta}")


@dataclass(frozen=True, order=True)
class Position:
    """A named 3-D point in world coordinates (metres)."""

    name: str
    xyz: tuple[float, float, float]

    def __post_init__(self) -> None:
        check_name(self.name, "position name")
        if len(self.xyz) != 3:
            raise ValueError(f"position {self.name} needs 3 coordinates")


@dataclass(frozen=True)
class Domain:
    """A PDDL domain: types, constants, predicates, basic actions and meta-actions.

    `functions` are the numeric functions declared for action costs (`total-cost` and the
    static ones costs refer to); `unions` name the `(either a b)` types parameters use, each
    as (synthetic type name, member types).
    """

    def __hash__(self) -> int:
        return _cached_hash(self)

    def __getstate__(self) -> dict[str, object]:
        return _state_without_hash(self)

    name: str
    types: tuple[TypeDef, ...] = ()
    predicates: tuple[Predicate, ...] = ()
    actions: tuple[Action, ...] = ()
    meta_actions: tuple[MetaAction, ...] = ()
    constants: tuple[tuple[str, str], ...] = ()
    requirements: tuple[str, ...] = ()
    functions: tuple[Predicate, ...] = ()
    unions: tuple[tuple[str, tuple[str, ...]], ...] = ()

    def __post_init__(self) -> None:
        check_name(self.name, "domain name")
        names = [a.name for a in self.all_actions()]
        if len(set(names)) != len(names):
            dup = sorted({n for n in names if names.count(n) > 1})
            raise ValueError(f"domain {self.name}: duplicate action names {dup}")

    def all_actions(self) -> tuple[Action, ...]:
        """Basic actions followed by the meta-actions' action schemas."""
        return self.actions + tuple(m.action for m in self.meta_actions)

    @functools.cached_property
    def _action_index(self) -> dict[str, Action]:
        return {a.name: a for a in self.all_actions()}

    @functools.cached_property
    def _meta_index(self) -> dict[str, MetaAction]:
        return {m.name: m for m in self.meta_actions}

    @functools.cached_property
    def _predicate_index(self) -> dict[str, Predicate]:
        return {p.name: p for p in self.predicates}

    def action(self, name: str) -> Action:
        """The action (basic or meta) called `name`; KeyError if none."""
        return self._action_index[name]

    def has_action(self, name: str) -> bool:
        return name in self._action_index

    def meta_action(self, name: str) -> MetaAction | None:
        """The meta-action called `name`, or None if it is basic or unknown."""
        return self._meta_index.get(name)

    def predicate(self, name: str) -> Predicate:
        """The predicate called `name`; KeyError if none."""
        return self._predicate_index[name]

    def has_predicate(self, name: str) -> bool:
        return name in self._predicate_index

    @functools.cached_property
    def hierarchy(self) -> TypeHierarchy:
        return TypeHierarchy.of(self.types, self.unions)

    @property
    def has_costs(self) -> bool:
        """True if some action has a cost effect."""
        return any(a.cost is not None for a in self.all_actions())

    def with_meta_action(self, meta: MetaAction) -> Domain:
        """This domain plus `meta` (replacing a meta-action of the same name)."""
        kept = tuple(m for m in self.meta_actions if m.name != meta.name)
        return replace(self, meta_actions=(*kept, meta))

    def with_types(self, types: Iterable[TypeDef]) -> Domain:
        """This domain plus the types not yet declared."""
        have = {t.name for t in self.types}
        new = tuple(t for t in types if t.name not in have and t.name != ROOT_TYPE)
        return replace(self, types=self.types + new) if new else self


@dataclass(frozen=True)
class TypeHierarchy:
    """Parent links of a set of types; every chain ends at `object`. A union type (PDDL's
    `(either a b)`) has no parent: its members and their subtypes are its subtypes."""

    parents: tuple[tuple[str, str], ...]
    unions: tuple[tuple[str, tuple[str, ...]], ...] = ()

    @staticmethod
    def of(
        types: Iterable[TypeDef], unions: tuple[tuple[str, tuple[str, ...]], ...] = ()
    ) -> TypeHierarchy:
        return TypeHierarchy(tuple(sorted((t.name, t.parent) for t in types)), unions)

    @functools.cached_property
    def _parent(self) -> dict[str, str]:
        return dict(self.parents)

    @functools.cached_property
    def _union(self) -> dict[str, tuple[str, ...]]:
        return dict(self.unions)

    def ancestors(self, name: str) -> tuple[str, ...]:
        """`name` followed by its ancestors up to `object`; raises on a cycle."""
        chain = [name]
        seen = {name}
        current = name
        while current != ROOT_TYPE:
            current = self._parent.get(current, ROOT_TYPE)
            if current in seen:
                raise ValueError(f"type cycle through {current}")
            chain.append(current)
            seen.add(current)
        return tuple(chain)

    def is_subtype(self, name: str, of: str) -> bool:
        """True if `name` equals `of` or descends from it (or, for a union `of`, from one of
        its members; a union `name` must be within `of` with every member)."""
        if name == of:
            return True
        members = self._union.get(name)
        if members is not None:
            return all(self.is_subtype(m, of) for m in members)
        members = self._union.get(of)
        if members is not None:
            return any(self.is_subtype(name, m) for m in members)
        return of in self.ancestors(name)

    def known(self, name: str) -> bool:
        return name == ROOT_TYPE or name in self._parent or name in self._union

    def members(self, name: str) -> tuple[str, ...]:
        """The member types of a union type; `(name,)` for any other type."""
        return self._union.get(name, (name,))

    def children(self, name: str) -> tuple[str, ...]:
        return tuple(sorted(c for c, p in self.parents if p == name))


@dataclass(frozen=True)
class Problem:
    """A PDDL problem: objects (each with one or more types), initial atoms and a goal.

    `function_values` are the initial values of numeric functions (`(= (road-length a b) 3)`)
    and `minimize_cost` is `(:metric minimize (total-cost))`.
    """

    name: str
    domain_name: str
    objects: tuple[tuple[str, tuple[str, ...]], ...] = ()
    init: frozenset[Atom] = frozenset()
    goal: tuple[Literal, ...] = ()
    function_values: tuple[tuple[Atom, int], ...] = ()
    minimize_cost: bool = False

    def __post_init__(self) -> None:
        check_name(self.name, "problem name")
        check_name(self.domain_name, "domain name")
        for obj, types in self.objects:
            check_name(obj, "object name")
            if not types:
                raise ValueError(f"object {obj} has no type")

    @functools.cached_property
    def object_types(self) -> dict[str, tuple[str, ...]]:
        return dict(self.objects)


class PositionConflict(ValueError):
    """A learned position would move: committed positions are immutable."""


@dataclass(frozen=True, order=True)
class GoalRecord:
    """A goal this knowledge reaches by planning: its literals and the scene's initial-state
    variant (`""`: the base scene) it was reached from. `how` is `learned` (an extension was
    verified for it) or `planned` (the knowledge of the time solved it by planning alone).

    Every version keeps the records of the goals its knowledge is known to solve; a new version
    is committed only if it still solves all of them (no forgetting). `verified` is the digest
    of a plan seen to reach the goal from the variant's initial state together with what its
    execution depends on (see `workers.explore.verification.plan_digest`): a re-check that
    plans exactly that need not execute it again, since execution is deterministic. It may
    hold several digests, separated by spaces: the other planners' plans that were seen to
    reach the goal as well (the soundness check plans with several)."""

    goal: tuple[Literal, ...]
    variant: str = ""
    how: str = "learned"
    verified: str = ""

    def __post_init__(self) -> None:
        if not self.goal:
            raise ValueError("a goal record needs a goal")
        if self.variant:
            check_name(self.variant, "variant name")
        if self.how not in ("learned", "planned"):
            raise ValueError(f"goal record: how must be learned or planned, not {self.how!r}")
        if self.verified and not all(
            d and all(c in "0123456789abcdef" for c in d) for d in self.verified.split(" ")
        ):
            raise ValueError("goal record: verified must be hex digests separated by spaces")

    @property
    def verified_digests(self) -> tuple[str, ...]:
        """The digests in `verified`: of the plan the robot's own planner makes, then of the
        other planners' plans that were seen to reach the goal too."""
        return tuple(self.verified.split(" ")) if self.verified else ()

    @property
    def key(self) -> tuple[str, str]:
        """What identifies the record: the goal's text and the variant."""
        return (self.goal_text, self.variant)

    @property
    def goal_text(self) -> str:
        return " ".join(str(g) for g in self.goal)

    def __str__(self) -> str:
        return self.goal_text + (f" [{self.variant}]" if self.variant else "")


@dataclass(frozen=True)
class KnowledgeBase:
    """All the robot knows symbolically: its domain, its objects and their types, and the
    named positions learned meta-actions refer to.

    Objects may carry several types at once (the extender gives the objects used by a new
    meta-action a fresh sub-type per parameter, in addition to the types they had).
    """

    def __hash__(self) -> int:
        return _cached_hash(self)

    def __getstate__(self) -> dict[str, object]:
        return _state_without_hash(self)

    domain: Domain
    objects: tuple[tuple[str, tuple[str, ...]], ...] = ()
    positions: tuple[Position, ...] = ()
    scene: str = ""
    #: the goals this knowledge is known to reach by planning (see `GoalRecord`)
    goals: tuple[GoalRecord, ...] = ()

    def __post_init__(self) -> None:
        names = [o for o, _ in self.objects]
        if len(set(names)) != len(names):
            raise ValueError("knowledge base: an object is listed twice")
        for obj, types in self.objects:
            check_name(obj, "object name")
            for t in types:
                check_name(t, "type name")

    @functools.cached_property
    def object_types(self) -> dict[str, tuple[str, ...]]:
        return dict(self.objects)

    @functools.cached_property
    def position_index(self) -> dict[str, Position]:
        return {p.name: p for p in self.positions}

    def objects_of_type(self, type_name: str) -> tuple[str, ...]:
        """Objects (and domain constants) with a type equal to or below `type_name`, sorted."""
        h = self.domain.hierarchy
        out = {
            obj
            for obj, types in self.all_objects()
            if any(h.is_subtype(t, type_name) for t in types)
        }
        return tuple(sorted(out))

    @functools.cached_property
    def _all_object_types(self) -> dict[str, tuple[str, ...]]:
        return dict(self.all_objects())

    def fits(self, obj: str, type_name: str) -> bool:
        """True if one of `obj`'s types (see `all_objects`) is known to the domain's hierarchy
        and is `type_name` or a subtype of it; False for an object (or constant) not listed."""
        h = self.domain.hierarchy
        return any(
            h.known(t) and h.is_subtype(t, type_name) for t in self._all_object_types.get(obj, ())
        )

    def all_objects(self) -> Iterator[tuple[str, tuple[str, ...]]]:
        """Domain constants then objects, each with its types."""
        seen: set[str] = set()
        for name, t in self.domain.constants:
            seen.add(name)
            yield name, (t, *self.object_types.get(name, ()))
        for name, types in self.objects:
            if name not in seen:
                yield name, types

    def with_object_types(self, obj: str, types: Iterable[str]) -> KnowledgeBase:
        """This KB where `obj` also carries `types` (an unknown object is added)."""
        current = list(self.object_types.get(obj, ()))
        for t in types:
            if t not in current:
                current.append(t)
        objs = dict(self.objects)
        objs[obj] = tuple(current)
        return replace(self, objects=tuple(objs.items()))

    def with_position(self, position: Position) -> KnowledgeBase:
        """This KB plus `position`. A position of that name must not exist elsewhere: learned
        positions never move (PositionConflict), since what was verified there relies on them.
        Adding the same position again changes nothing."""
        have = self.position_index.get(position.name)
        if have is not None:
            if tuple(have.xyz) != tuple(position.xyz):
                raise PositionConflict(
                    f"position {position.name} is at {have.xyz}; it cannot move to {position.xyz}"
                )
            return self
        return replace(self, positions=(*self.positions, position))

    def fresh_position_name(self, base: str, taken: Iterable[str] = ()) -> str:
        """`base` if no object or position has that name, else `base-2`, `base-3`, ..."""
        used = set(self.position_index) | set(self.object_types) | set(taken)
        used |= {c for c, _ in self.domain.constants}
        if base not in used:
            return base
        k = 2
        while f"{base}-{k}" in used:
            k += 1
        return f"{base}-{k}"

    def on_scene_objects(self, scene: KnowledgeBase) -> KnowledgeBase:
        """This knowledge acting on the objects of `scene` (the robot's initial knowledge of
        another initial-state variant): the scene's objects with their types, plus the types
        this KB learned for objects of the same name, plus this KB's learned positions and
        what it says of the domain's constants."""
        learned = self.object_types
        objects = []
        for name, types in scene.objects:
            extra = tuple(t for t in learned.get(name, ()) if t not in types)
            objects.append((name, (*types, *extra)))
        have = scene.object_types
        constants = {c for c, _ in self.domain.constants}
        # learned positions, and the learned types of domain constants (a knowledge base of
        # older days made the robot a parameter with a type of its own)
        objects += [
            (o, ts)
            for o, ts in self.objects
            if (o in self.position_index or o in constants) and o not in have
        ]
        return replace(self, objects=tuple(objects))

    def with_learned(self, other: KnowledgeBase) -> KnowledgeBase:
        """`other`'s domain, positions and goal records over the objects of both: what was
        learned acting on one variant's objects (`other`), kept for every object this KB knows
        (types only grow)."""
        types = {o: list(ts) for o, ts in self.objects}
        order = [o for o, _ in self.objects]
        for o, ts in other.objects:
            if o not in types:
                types[o] = []
                order.append(o)
            types[o].extend(t for t in ts if t not in types[o])
        return replace(other, objects=tuple((o, tuple(types[o])) for o in order))

    @functools.cached_property
    def goal_index(self) -> dict[tuple[str, str], GoalRecord]:
        return {g.key: g for g in self.goals}

    def with_goal(self, record: GoalRecord) -> KnowledgeBase:
        """This KB with `record` among its goals (a `learned` record replaces a `planned` one
        for the same goal; otherwise an existing record is kept)."""
        have = self.goal_index.get(record.key)
        if have is not None and (have.how == "learned" or record.how == "planned"):
            return self
        kept = tuple(g for g in self.goals if g.key != record.key)
        return replace(self, goals=(*kept, record))
