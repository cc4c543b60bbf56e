"""Grounding: the operators relaxed-reachable from the initial state, static facts pruned away.

As in Fast Downward's translator, an action is instantiated only with bindings whose positive
preconditions can all become true when deletes are ignored (a semi-naive fixpoint: each
binding is found when the last of its precondition atoms is reached). Types and static facts
are join conditions; parameters are bound in an order the preconditions drive (most bound
variables first), and equality and negative static preconditions prune as soon as their
variables are bound.

A grounding depends on the domain, the objects, the static facts (atoms of predicates no action
changes) and the function values costs read. The fluent part of the initial state only decides
which operators are reachable: a grounding made from fluent atoms R serves every call whose
fluent atoms lie within R's relaxed closure (everything reachable from them was reachable from
R), so one grounding serves the thousands of calls sequence completion makes.
"""

from __future__ import annotations

import functools
import threading
import time
from collections import OrderedDict
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from operator import itemgetter
from typing import NamedTuple

from domains_store.model import ROOT_TYPE, Action, Atom, Domain, Literal, MetaAction

#: Atoms inside grounding are (predicate, args) tuples: it is on the planner's hot path.
_Fact = tuple[str, tuple[str, ...]]
#: A term of a schema: an int is a parameter index, a str an object (constant) name.
_Terms = tuple[int | str, ...]


class GroundingTimeout(TimeoutError):
    """Grounding did not finish before its deadline."""


class GroundOperator(NamedTuple):
    """A ground action over fluent atoms, given as indices into `GroundTask.atoms`.

    `cost` is what the action adds to total-cost (0 for an action without a cost effect).
    (A named tuple rather than a dataclass: grounding builds hundreds of thousands.)"""

    name: str
    args: tuple[str, ...]
    pre_pos: tuple[int, ...]
    pre_neg: tuple[int, ...]
    add: tuple[int, ...]
    delete: tuple[int, ...]
    cost: int = 0


@dataclass(frozen=True)
class GroundTask:
    """The reachable ground operators of a (domain, objects, static facts, costs) task.

    `atoms` are the fluent atoms some operator mentions; `reached` are all fluent atoms that
    are relaxed-reachable from the fluent atoms grounding started from; `static` are the static
    facts that held, and `fluent_predicates` tells which atoms can change. `missing_cost`
    names a cost function value the problem lacks (such operators cost 0; a planner asked
    to minimise cost reports the error).
    """

    atoms: tuple[Atom, ...]
    operators: tuple[GroundOperator, ...]
    static: frozenset[Atom]
    fluent_predicates: frozenset[str]
    reached: frozenset[Atom] = frozenset()
    missing_cost: str = ""

    @functools.cached_property
    def index(self) -> dict[Atom, int]:
        return {a: i for i, a in enumerate(self.atoms)}

    @functools.cached_property
    def achievable(self) -> frozenset[int]:
        """Atoms some operator adds."""
        return frozenset(i for op in self.operators for i in op.add)

    @functools.cached_property
    def deletable(self) -> frozenset[int]:
        """Atoms some operator deletes."""
        return frozenset(i for op in self.operators for i in op.delete)

    def covers(self, fluent: frozenset[Atom]) -> bool:
        """True if every operator reachable from `fluent` is among these operators."""
        return fluent <= self.reached


@functools.lru_cache(maxsize=64)
def fluent_predicates(domain: Domain) -> frozenset[str]:
    """Predicates that appear in some action's effects, universal deletes included (memoised:
    asked on every planner call and every fill)."""
    return frozenset(p for a in domain.all_actions() for p in a.changed_predicates)


def split_static(domain: Domain, state: frozenset[Atom]) -> tuple[frozenset[Atom], frozenset[Atom]]:
    """Split a state into (static facts, fluent facts) for `domain`."""
    fluent = fluent_predicates(domain)
    static = frozenset(a for a in state if a.predicate not in fluent)
    return static, frozenset(state - static)


def _objects_by_type(
    domain: Domain, objects: tuple[tuple[str, tuple[str, ...]], ...]
) -> dict[str, frozenset[str]]:
    """Objects of each type (with subtypes, and union types' members)."""
    hierarchy = domain.hierarchy
    by_type: dict[str, set[str]] = {ROOT_TYPE: set()}
    for obj, types in objects:
        by_type[ROOT_TYPE].add(obj)
        for t in types:
            for anc in hierarchy.ancestors(t) if hierarchy.known(t) else (t,):
                by_type.setdefault(anc, set()).add(obj)
    for union, members in domain.unions:
        by_type[union] = set().union(*(by_type.get(m, set()) for m in members))
    return {t: frozenset(objs) for t, objs in by_type.items()}


_Inst = Callable[[tuple[str, ...]], tuple[str, ...]]


def _instantiator(ts: _Terms) -> _Inst:
    """A fast function from a binding to the arguments `ts` stands for."""
    if not ts:
        return lambda b: ()
    if all(isinstance(t, int) for t in ts):
        if len(ts) == 1:
            i = ts[0]
            return lambda b: (b[i],)  # type: ignore[index]
        return itemgetter(*ts)
    return lambda b: tuple(b[t] if isinstance(t, int) else t for t in ts)


@dataclass(frozen=True)
class _Checks:
    """Tests decidable once some parameters are bound: parameter types, (in)equalities and
    negative static preconditions."""

    types: tuple[tuple[int, frozenset[str]], ...] = ()
    equal: tuple[tuple[bool, int | str, int | str], ...] = ()
    absent: tuple[tuple[str, _Terms], ...] = ()

    def __bool__(self) -> bool:
        return bool(self.types or self.equal or self.absent)

    def hold(self, values: list[str], static: set[_Fact]) -> bool:
        for i, objs in self.types:
            if values[i] not in objs:
                return False
        for positive, a, b in self.equal:
            va = values[a] if isinstance(a, int) else a
            vb = values[b] if isinstance(b, int) else b
            if (va == vb) != positive:
                return False
        for pred, ts in self.absent:
            if (pred, tuple(values[t] if isinstance(t, int) else t for t in ts)) in static:
                return False
        return True


@dataclass(frozen=True)
class _Step:
    """One join step: match condition `pred(terms)` (or, with `enumerate_param` >= 0, bind that
    parameter to every object of its type). `bound` are the term positions whose values are
    known before the step, `binds` the (position, parameter) pairs it fixes, and `checks` the
    tests that become decidable after it."""

    pred: str
    static: bool
    terms: _Terms
    bound: tuple[int, ...]
    binds: tuple[tuple[int, int], ...]
    checks: _Checks
    enumerate_param: int = -1


#: A pending test: (kind, data, parameters it needs).
_Pending = tuple[str, object, frozenset[int]]


def _vars(ts: _Terms) -> frozenset[int]:
    return frozenset(t for t in ts if isinstance(t, int))


def _ready(pending: list[_Pending], bound: set[int]) -> tuple[_Checks, list[_Pending]]:
    """Split `pending` into the checks decidable with `bound` and the rest."""
    types: list[tuple[int, frozenset[str]]] = []
    equal: list[tuple[bool, int | str, int | str]] = []
    absent: list[tuple[str, _Terms]] = []
    rest: list[_Pending] = []
    for kind, data, need in pending:
        if not need <= bound:
            rest.append((kind, data, need))
        elif kind == "type":
            types.append(data)  # type: ignore[arg-type]
        elif kind == "equal":
            equal.append(data)  # type: ignore[arg-type]
        else:
            absent.append(data)  # type: ignore[arg-type]
    return _Checks(tuple(types), tuple(equal), tuple(absent)), rest


class _Schema:
    """An action prepared for grounding: its conditions as join relations, and templates."""

    def __init__(
        self,
        action: Action,
        meta: MetaAction | None,
        fluent: frozenset[str],
        by_type: dict[str, frozenset[str]],
    ) -> None:
        self.action = action
        params = action.parameters
        self.arity = len(params)
        pos = {p.name: i for i, p in enumerate(params)}

        def terms(lit: Literal) -> _Terms:
            return tuple(pos.get(a, a) for a in lit.atom.args)

        self.conds: list[tuple[str, bool, _Terms]] = []  # (pred, static?, terms), positive
        self.eq: list[tuple[bool, _Terms]] = []
        self.neg_static: list[tuple[str, _Terms]] = []
        self.pre_pos: list[tuple[str, _Terms]] = []
        self.pre_neg: list[tuple[str, _Terms]] = []
        for lit in action.preconditions:
            pred = lit.atom.predicate
            if pred == "=":
                self.eq.append((lit.positive, terms(lit)))
            elif pred in fluent:
                (self.pre_pos if lit.positive else self.pre_neg).append((pred, terms(lit)))
                if lit.positive:
                    self.conds.append((pred, False, terms(lit)))
            elif lit.positive:
                self.conds.append((pred, True, terms(lit)))
            else:
                self.neg_static.append((pred, terms(lit)))
        self.add = [(lit.atom.predicate, terms(lit)) for lit in action.effects if lit.positive]
        self.delete = [
            (lit.atom.predicate, terms(lit)) for lit in action.effects if not lit.positive
        ]
        # Universal deletes: their own variables stay names beginning with '?' (no object's
        # name does), matched against the reached atoms when the operator is built.
        self.wipes: list[tuple[str, tuple[int | str, ...]]] = [
            (u.atom.predicate, tuple(pos.get(a, a) for a in u.atom.args))
            for u in action.universal_deletes
        ]
        self.add_i = [(p, _instantiator(ts)) for p, ts in self.add]
        self.delete_i = [(p, _instantiator(ts)) for p, ts in self.delete]
        self.pre_pos_i = [(p, _instantiator(ts)) for p, ts in self.pre_pos]
        self.pre_neg_i = [(p, _instantiator(ts)) for p, ts in self.pre_neg]
        self.types: list[frozenset[str] | None] = [
            None if p.type == ROOT_TYPE else by_type.get(p.type, frozenset()) for p in params
        ]
        self.all_objects = by_type[ROOT_TYPE]
        cost = action.cost
        self.cost: tuple[int, str, _Terms] = (
            (0, "", ())
            if cost is None
            else (cost.constant, cost.function, tuple(pos.get(a, a) for a in cost.args))
        )
        # Learned position parameters may only take the recorded values.
        self.allowed: list[dict[int, str]] = (
            [{pos[k]: v for k, v in p if k in pos} for p in meta.parameterizations]
            if meta is not None and meta.parameterizations
            else []
        )
        self._plans: dict[int, list[_Step]] = {}

    def plan(self, trigger: int, static_sizes: dict[str, int]) -> list[_Step]:
        """The join order after condition `trigger` matched (-1: no trigger). The first step
        only holds the checks decidable before any join."""
        cached = self._plans.get(trigger)
        if cached is not None:
            return cached
        bound: set[int] = set(_vars(self.conds[trigger][2])) if trigger >= 0 else set()
        pending: list[_Pending] = []
        for positive, ts in self.eq:
            pending.append(("equal", (positive, ts[0], ts[1]), _vars(ts)))
        for pred, ts in self.neg_static:
            pending.append(("absent", (pred, ts), _vars(ts)))
        for i, types in enumerate(self.types):
            # The trigger's parameters have their types checked when it is matched.
            if types is not None and i not in bound:
                pending.append(("type", (i, types), frozenset({i})))
        first, pending = _ready(pending, bound)
        steps = [_Step("", True, (), (), (), first, -2)]
        remaining = [j for j in range(len(self.conds)) if j != trigger]

        def score(j: int) -> tuple[int, int, int, int]:
            pred, static, ts = self.conds[j]
            vs = _vars(ts)
            return (
                int(vs <= bound),
                len(vs & bound),
                int(static),
                -static_sizes.get(pred, 1 << 30) if static else 0,
            )

        while remaining or len(bound) < self.arity:
            if remaining:
                j = max(remaining, key=score)
                remaining.remove(j)
                pred, static, ts = self.conds[j]
                known = [k for k, t in enumerate(ts) if not isinstance(t, int) or t in bound]
                binds: list[tuple[int, int]] = []
                for k, t in enumerate(ts):
                    if isinstance(t, int) and t not in bound:
                        binds.append((k, t))
                        bound.add(t)
                checks, pending = _ready(pending, bound)
                steps.append(_Step(pred, static, ts, tuple(known), tuple(binds), checks))
            else:
                p = min(set(range(self.arity)) - bound)
                bound.add(p)
                # Enumerating by type makes the type check of `p` moot.
                pending = [x for x in pending if not (x[0] == "type" and x[2] == {p})]
                checks, pending = _ready(pending, bound)
                steps.append(_Step("", True, (), (), (), checks, p))
        self._plans[trigger] = steps
        return steps


class _Grounder:
    """One grounding run: the semi-naive relaxed-reachability fixpoint."""

    def __init__(
        self,
        domain: Domain,
        objects: tuple[tuple[str, tuple[str, ...]], ...],
        static: frozenset[Atom],
        values: dict[_Fact, int],
        deadline: float | None,
    ) -> None:
        self.fluent = fluent_predicates(domain)
        self.by_type = _objects_by_type(domain, objects)
        self.static_facts: set[_Fact] = {(a.predicate, a.args) for a in static}
        self.static_by_pred: dict[str, list[tuple[str, ...]]] = {}
        for pred, args in sorted(self.static_facts):
            self.static_by_pred.setdefault(pred, []).append(args)
        self.static_sizes = {p: len(v) for p, v in self.static_by_pred.items()}
        self.values = values
        self.deadline = deadline
        metas = {m.name: m for m in domain.meta_actions}
        self.schemas = [
            _Schema(a, metas.get(a.name), self.fluent, self.by_type) for a in domain.all_actions()
        ]
        self.triggers: dict[str, list[tuple[_Schema, int]]] = {}
        for s in self.schemas:
            for j, (pred, static_cond, _) in enumerate(s.conds):
                if not static_cond:
                    self.triggers.setdefault(pred, []).append((s, j))
        # Relations to join against: static facts, and fluent atoms processed so far.
        self.processed: set[_Fact] = set()
        self.indices: dict[
            tuple[str, tuple[int, ...]], dict[tuple[str, ...], list[tuple[str, ...]]]
        ] = {}
        self.index_keys: dict[str, list[tuple[int, ...]]] = {}
        self.by_pred: dict[str, list[tuple[str, ...]]] = {}
        self.reached: set[_Fact] = set()
        self.queue: list[_Fact] = []
        self.found: dict[int, set[tuple[str, ...]]] = {id(s): set() for s in self.schemas}
        self.instances: list[tuple[_Schema, tuple[str, ...]]] = []
        self.missing = ""  # the first cost without a value, if any

    def _index(self, pred: str, positions: tuple[int, ...], static: bool) -> dict:
        key = (pred, positions)
        idx = self.indices.get(key)
        if idx is None:
            idx = {}
            if static:
                facts = self.static_by_pred.get(pred, [])
            else:
                facts = self.by_pred.get(pred, [])
                self.index_keys.setdefault(pred, []).append(positions)
            for args in facts:
                idx.setdefault(tuple(args[k] for k in positions), []).append(args)
            self.indices[key] = idx
        return idx

    def _process(self, fact: _Fact) -> None:
        pred, args = fact
        self.processed.add(fact)
        self.by_pred.setdefault(pred, []).append(args)
        for positions in self.index_keys.get(pred, ()):
            self.indices[(pred, positions)].setdefault(
                tuple(args[k] for k in positions), []
            ).append(args)

    def _join(
        self, schema: _Schema, plan: list[_Step], k: int, values: list[str]
    ) -> Iterator[None]:
        """Extend `values` through plan steps k..; yields once per complete binding."""
        if k == len(plan):
            yield None
            return
        step = plan[k]
        static = self.static_facts
        checks = step.checks
        if step.enumerate_param == -2:  # the checks decidable before any step
            if not checks or checks.hold(values, static):
                yield from self._join(schema, plan, k + 1, values)
            return
        if step.enumerate_param >= 0:
            p = step.enumerate_param
            types = schema.types[p]
            for obj in sorted(types if types is not None else schema.all_objects):
                values[p] = obj
                if not checks or checks.hold(values, static):
                    yield from self._join(schema, plan, k + 1, values)
            return
        ts = step.terms
        if not step.binds:
            fact = (step.pred, tuple(values[t] if isinstance(t, int) else t for t in ts))
            present = (fact in static) if step.static else (fact in self.processed)
            if present and (not checks or checks.hold(values, static)):
                yield from self._join(schema, plan, k + 1, values)
            return
        key = tuple(values[t] if isinstance(t, int) else t for t in (ts[i] for i in step.bound))
        candidates = self._index(step.pred, step.bound, step.static).get(key, ())
        binds = step.binds
        repeated = len(binds) < len(ts) - len(step.bound)
        for args in candidates:
            for pos, param in binds:
                values[param] = args[pos]
            # A parameter repeated in the condition must match at every position.
            if repeated and any(
                isinstance(t, int) and args[i] != values[t] for i, t in enumerate(ts)
            ):
                continue
            if not checks or checks.hold(values, static):
                yield from self._join(schema, plan, k + 1, values)

    def _emit(self, schema: _Schema, values: list[str]) -> None:
        binding = tuple(values)
        seen = self.found[id(schema)]
        if binding in seen:
            return
        if schema.allowed and not any(
            all(binding[i] == v for i, v in p.items()) for p in schema.allowed
        ):
            return
        seen.add(binding)
        self.instances.append((schema, binding))
        for pred, make in schema.add_i:
            fact = (pred, make(binding))
            if fact not in self.reached:
                self.reached.add(fact)
                self.queue.append(fact)

    def _run(self, schema: _Schema, trigger: int, values: list[str]) -> None:
        for _ in self._join(schema, schema.plan(trigger, self.static_sizes), 0, values):
            self._emit(schema, values)

    def run(self, fluent_init: frozenset[Atom]) -> None:
        for a in sorted(fluent_init):  # sorted: the same run, whatever the hash seed
            fact = (a.predicate, a.args)
            if fact not in self.reached:
                self.reached.add(fact)
                self.queue.append(fact)
        for schema in self.schemas:
            if not any(not static for _, static, _ in schema.conds):
                self._run(schema, -1, [""] * schema.arity)
        processed = 0
        while self.queue:
            fact = self.queue.pop()
            self._process(fact)
            processed += 1
            if (
                self.deadline is not None
                and processed % 64 == 0
                and time.perf_counter() > self.deadline
            ):
                raise GroundingTimeout("grounding did not finish in time")
            pred, args = fact
            for schema, j in self.triggers.get(pred, ()):
                _, _, ts = schema.conds[j]
                if len(ts) != len(args):
                    continue
                values = [""] * schema.arity
                ok = True
                for t, arg in zip(ts, args, strict=True):
                    if isinstance(t, int):
                        if values[t] and values[t] != arg:
                            ok = False
                            break
                        values[t] = arg
                    elif t != arg:
                        ok = False
                        break
                if not ok:
                    continue
                types = schema.types
                if any(
                    isinstance(t, int) and types[t] is not None and values[t] not in types[t]  # type: ignore[operator]
                    for t in ts
                ):
                    continue
                self._run(schema, j, values)

    def task(self, static: frozenset[Atom]) -> GroundTask:
        atoms: dict[_Fact, int] = {}
        reached = self.reached

        def idx(fact: _Fact) -> int:
            i = atoms.get(fact)
            if i is None:
                i = atoms[fact] = len(atoms)
            return i

        ops: list[GroundOperator] = []
        by_predicate: dict[str, list[_Fact]] = {}
        wiped: dict[tuple[str, tuple[str, ...]], list[_Fact]] = {}
        for fact in sorted(reached):
            by_predicate.setdefault(fact[0], []).append(fact)
        order = {id(s): i for i, s in enumerate(self.schemas)}
        # In action then argument order, as Fast Downward's tie-breaking sees them: plans do
        # not depend on the order the fixpoint found the operators in.
        self.instances.sort(key=lambda sb: (order[id(sb[0])], sb[1]))
        for schema, binding in self.instances:
            pre_pos = {idx((p, make(binding))) for p, make in schema.pre_pos_i}
            # A negative precondition on an atom that can never be true always holds.
            neg_facts = [(p, make(binding)) for p, make in schema.pre_neg_i]
            pre_neg = {idx(f) for f in neg_facts if f in reached}
            if pre_pos & pre_neg:
                continue
            add = {idx((p, make(binding))) for p, make in schema.add_i}
            # Deletes first, then adds: an atom both deleted and added ends up true.
            del_facts = [(p, make(binding)) for p, make in schema.delete_i]
            for pred, ts in schema.wipes:
                fixed = tuple(binding[t] if isinstance(t, int) else t for t in ts)
                hit = wiped.get((pred, fixed))
                if hit is None:
                    hit = wiped[(pred, fixed)] = _matching(by_predicate.get(pred, ()), fixed)
                del_facts.extend(hit)
            delete = {idx(f) for f in del_facts if f in reached} - add
            ops.append(
                GroundOperator(
                    schema.action.name,
                    binding,
                    tuple(sorted(pre_pos)),
                    tuple(sorted(pre_neg)),
                    tuple(sorted(add)),
                    tuple(sorted(delete)),
                    self._cost(schema, binding) if schema.cost[0] or schema.cost[1] else 0,
                )
            )
        atom_list = tuple(Atom.trusted(p, a) for p, a in atoms)
        return GroundTask(
            atom_list,
            tuple(ops),
            static,
            self.fluent,
            frozenset(Atom.trusted(p, a) for p, a in reached),
            self.missing,
        )

    def _cost(self, schema: _Schema, binding: tuple[str, ...]) -> int:
        constant, function, ts = schema.cost
        if not function:
            return constant
        fact = (function, tuple(binding[t] if isinstance(t, int) else t for t in ts))
        value = self.values.get(fact)
        if value is None:
            if not self.missing:
                self.missing = f"({function} {' '.join(fact[1])}) has no value"
            return 0
        return value


def _matching(facts: list[_Fact] | tuple[()], ts: tuple[str, ...]) -> list[_Fact]:
    """The facts a universal delete with terms `ts` (its parameters filled in) deletes: fixed
    terms equal, its own variables ('?x') one value each wherever they occur."""
    out = []
    for fact in facts:
        args = fact[1]
        if len(args) != len(ts):
            continue
        seen: dict[str, str] = {}
        for t, a in zip(ts, args, strict=True):
            if t.startswith("?"):
                if seen.setdefault(t, a) != a:
                    break
            elif t != a:
                break
        else:
            out.append(fact)
    return out


_CACHE: OrderedDict[tuple[object, ...], GroundTask] = OrderedDict()
_CACHE_SIZE = 64
_LOCK = threading.Lock()


def ground(
    domain: Domain,
    objects: tuple[tuple[str, tuple[str, ...]], ...],
    static: frozenset[Atom],
    fluent: frozenset[Atom],
    function_values: tuple[tuple[Atom, int], ...] = (),
    deadline: float | None = None,
) -> GroundTask:
    """The operators of `domain` over `objects` that are relaxed-reachable from the fluent
    atoms `fluent` with static facts `static` (memoised: a grounding that covers `fluent` is
    reused; otherwise the task is grounded again from both atom sets, so it still covers the
    earlier calls).

    `fluent` is required: grounding from no fluent atoms reaches almost nothing. Raises
    GroundingTimeout past `deadline` (a `time.perf_counter()` value)."""
    key = (domain, objects, static, function_values)
    with _LOCK:
        hit = _CACHE.get(key)
        if hit is not None:
            _CACHE.move_to_end(key)
    if hit is not None and hit.covers(fluent):
        return hit
    start = fluent | hit.reached if hit is not None else fluent
    values = {(a.predicate, a.args): v for a, v in function_values}
    grounder = _Grounder(domain, objects, static, values, deadline)
    grounder.run(start)
    task = grounder.task(static)
    with _LOCK:
        _CACHE[key] = task
        _CACHE.move_to_end(key)
        while len(_CACHE) > _CACHE_SIZE:
            _CACHE.popitem(last=False)
    return task


def clear_cache() -> None:
    """Forget every memoised grounding (for measurements that must ground afresh)."""
    with _LOCK:
        _CACHE.clear()
