"""The MCTS baseline of the paper (§V-B; reference digest §6), over the robot's basic skills.

A tree whose nodes are world states (saved in the world) and whose edges are executed basic
actions. Every iteration descends from the root until it reaches a terminal node: at each node
it *expands* (executes a random untried option in simulation and creates the child) if the node
has untried options and either has no children, has only terminal children, or the progressive
widening law says so (floor(N^alpha) > floor((N-1)^alpha), N the node's visit count); otherwise
it *selects* the child with the best UCT score (wins/visits + c * sqrt(ln N_parent / n_child),
terminal children at -inf). There are no random rollouts: the descent keeps expanding until a
terminal node (the action failed, the depth reached `max_depth`, or the goal holds). The reward
is 1 at the goal, else 0, back-propagated along the path; the search stops at the first success.

Options of a node are the basic actions (no meta-actions) whose preconditions, in the robot's
model, hold in the node's observed state, with arguments drawn from the relevant objects (the
goal entities and the objects within 0.1 m of them; every object in the physics-free world) and
the constants. Position parameters get 2 plain and 2 reachable samples per node (the scene's
reach predicate, `in-reach`, holds for them); continuous skill parameters a fresh sample. An
option with a sampled position or continuous values is "infinite": when used it is replaced by
a fresh sample of the same action. Parameter sampling is the exploration's own
(`workers.explore.sampling`), so both methods share the same limits. Sampled positions are
objects of their node, so navigation can target them. The authors' navigation pruning applies
to the scene's navigation actions (its vocabulary says which: by default those with
`?current_pos` and `?goal_pos` parameters): none after a navigation, none to where the robot
is, one per goal. MCTS never extends the domain.

Memory is bounded: a terminal node leaves the tree (its parent only counts it), so every node
in the tree holds a saved world state, and the tree holds at most `max_nodes` of them (default
`MAX_NODES`); a new node past that prunes the least recently visited leaf, as a terminal node.
Saved world states are freed as soon as their node becomes terminal or is pruned, and all of
them when the search ends; the world is left in the state it was in when the search started.
Nodes keep their observed atoms as shared sets, and the memos are bounded in bytes.
"""

from __future__ import annotations

import itertools
import logging
import math
import random
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field, replace
from fractions import Fraction
from typing import TYPE_CHECKING

from domains_store.defaults import DEFAULT_CLOCK
from domains_store.model import Action, Atom, KnowledgeBase, Literal, Position
from domains_store.outcomes import JobOutcome
from scenarios.vocabulary import SceneVocabulary
from workers.execution import execute_step, goal_holds
from workers.explore.context import Cancelled, Clock, EventSink, Progress, clock_named
from workers.explore.goal import GoalOutcome
from workers.explore.mcts_memory import ByteBoundedCache, SharedSets
from workers.explore.observation import observe_state
from workers.explore.positions import PositionPool
from workers.explore.sampling import (
    Sampler,
    candidate_bindings,
    continuous_specs,
    relevant_objects,
    sample_continuous,
    sample_position,
    static_predicates,
)
from workers.explore.scene_info import scene_vocabulary
from workers.explore.step import Step
from workers.explore.verification import goal_entities
from workers.world import GeometricWorld, World

if TYPE_CHECKING:
    from workers.explore.goal_setup import GoalRunLog, GoalRunSetup

log = logging.getLogger(__name__)

#: Radius around the goal entities within which objects are candidate arguments (digest §6).
CLOSEBY_RADIUS = 0.1
#: Plain and reachable position samples drawn per node for each action with positions.
PLAIN_SAMPLES = 2
REACHABLE_SAMPLES = 2
#: Tries to find one position where the reach predicate holds.
REACHABLE_TRIES = 60
#: Inflation of the bounding boxes positions are sampled in (the exploration's default).
BBOX_INFLATION = 0.1
#: Bindings considered per action and position sample at most.
MAX_BINDINGS = 20000
#: Emit a progress event every this many iterations.
PROGRESS_EVERY = 25
#: Nodes the tree holds at most by default, in a world with geometry and in one without, so
#: that it holds about 80 MiB either way: each node keeps a saved world state, about 0.3 MiB
#: in PyBullet's rearrangement scene, about 6 KiB with its sets of atoms in the physics-free
#: rovers. Beyond it the least recently visited leaf is pruned.
MAX_NODES = 256
MAX_NODES_WITHOUT_GEOMETRY = 16384
#: Bytes the memo of ground preconditions and the memo of bindings may each hold.
CACHE_BYTES = 8 << 20


def widening_expands(n_visits: int, alpha: float) -> bool:
    """Progressive widening: True iff floor(N^alpha) > floor((N-1)^alpha) for N = `n_visits`.

    Before: `n_visits` >= 1 (the current visit counts) and 0 <= `alpha` <= 1. After: the law is
    evaluated exactly in integers for `alpha` as a fraction p/q (denominator at most 1000), so
    perfect powers are right where float powers are not (float gives floor(32**0.6) == 7)."""
    if n_visits < 1:
        raise ValueError(f"visit count must be at least 1, got {n_visits}")
    if not 0.0 <= alpha <= 1.0:
        raise ValueError(f"alpha must be in [0, 1], got {alpha}")
    frac = Fraction(alpha).limit_denominator(1000)
    return _floor_power(n_visits, frac) > _floor_power(n_visits - 1, frac)


def _floor_power(n: int, exponent: Fraction) -> int:
    """floor(n ** exponent) for n >= 0 and a non-negative fraction p/q, in exact integers."""
    if n == 0:
        return 0 if exponent > 0 else 1
    return _integer_root(n**exponent.numerator, exponent.denominator)


def _integer_root(m: int, q: int) -> int:
    """The largest k with k**q <= m (m >= 0, q >= 1), by Newton's method from above."""
    if q == 1 or m < 2:
        return m
    k = 1 << -(-m.bit_length() // q)  # k**q >= m
    while True:
        nxt = ((q - 1) * k + m // k ** (q - 1)) // q
        if nxt >= k:
            return k
        k = nxt


@dataclass(frozen=True)
class Option:
    """An untried edge of a node: a step, and how to draw a fresh one like it.

    `kind` is "finite" (no sampled values), "plain"/"reachable" (a sampled position of that
    kind) or "continuous" (only continuous values sampled). All but finite ones are infinite:
    when used, a fresh sample of the same action and other arguments takes their place."""

    step: Step
    kind: str = "finite"
    positions: tuple[str, ...] = ()

    @property
    def infinite(self) -> bool:
        return self.kind != "finite"


@dataclass(eq=False, slots=True)
class Node:
    """A tree node: the world state after `step` from `parent`.

    Invariant: a node is in its parent's `children` iff it is not terminal, and then
    `state_id` is a live saved world state (the root's lives until the search ends).
    Children that became terminal (failed, goal, depth, exhausted, pruned) leave the tree and
    are only counted, in `closed`: a terminal child is never selected again, so the search
    needs no more of it than that it existed."""

    depth: int
    index: int = 0  # creation order, 0 for the root
    step: Step | None = None
    parent: Node | None = None
    state_id: int | None = None
    terminal: bool = False
    goal: bool = False
    failed: bool = False
    untried: list[Option] = field(default_factory=list)
    children: list[Node] = field(default_factory=list)
    #: children that left the tree (terminal ones)
    closed: int = 0
    visits: int = 0
    wins: float = 0.0
    #: the iteration that last visited the node (what pruning goes by)
    last: int = 0
    #: the true atoms over the names observed in every node and the node's samples (the
    #: atoms over those names that are not in it are false); shared between equal nodes
    observed: frozenset[Atom] = frozenset()
    #: atoms of static predicates that hold (over observed names)
    static: frozenset[Atom] = frozenset()
    #: atoms measured live, over names not observed (e.g. a replacement sample)
    live: dict[Atom, bool] = field(default_factory=dict)
    #: position samples: (action, kind, one position per position parameter)
    samples: list[tuple[str, str, tuple[str, ...]]] = field(default_factory=list)
    sample_kind: dict[str, str] = field(default_factory=dict)

    def path(self) -> list[Step]:
        """The steps from the root to this node."""
        steps: list[Step] = []
        node: Node | None = self
        while node is not None and node.step is not None:
            steps.append(node.step)
            node = node.parent
        return steps[::-1]


@dataclass(frozen=True)
class Visit:
    """One decision at a node: what the widening law saw and what the search did."""

    depth: int
    node: int  # the node's creation index
    n_visits: int
    untried: int
    children: int
    all_children_terminal: bool
    expanded: bool
    node_step: Step | None = None  # the step that led to the node (None at the root)
    expanded_step: Step | None = None  # the step executed, when the node was expanded


@dataclass
class MCTSResult:
    """What one search did. `time_s` is the time to success, or the whole search time.

    `metrics` holds the counters (iterations, expansions, failed_actions, nodes, saves, frees,
    options, max_tree_depth) and the accumulated timers of the authors' code: t_check_expanding,
    t_select_child, t_expand (which contains t_execution, their time_sim, t_observe and most of
    t_sample_feasible)."""

    success: bool
    time_s: float
    iterations: int
    expansions: int
    sim_time_s: float
    max_tree_depth: int
    sequence: list[Step] = field(default_factory=list)
    metrics: dict[str, float | int] = field(default_factory=dict)
    stop_reason: str = ""

    def to_json(self) -> dict[str, object]:
        return {
            "success": self.success,
            "time_s": round(self.time_s, 4),
            "iterations": self.iterations,
            "expansions": self.expansions,
            "sim_time_s": round(self.sim_time_s, 4),
            "max_tree_depth": self.max_tree_depth,
            "sequence": [str(s) for s in self.sequence],
            "metrics": dict(self.metrics),
            "stop_reason": self.stop_reason,
        }


class _Search:
    """One MCTS run; `run()` once. Holds the tree, what sampling draws with, the counters."""

    def __init__(
        self,
        kb: KnowledgeBase,
        world: World,
        goal: tuple[Literal, ...],
        *,
        budget_s: float,
        seed: int,
        max_depth: int,
        alpha: float,
        c: float,
        on_event: EventSink | None,
        should_stop: Callable[[], bool] | None,
        trace: Callable[[Visit], None] | None,
        nav_pruning: bool,
        vocabulary: SceneVocabulary,
        clock: str = DEFAULT_CLOCK,
        max_nodes: int = MAX_NODES,
    ) -> None:
        self.kb, self.world, self.goal = kb, world, goal
        self.budget_s, self.max_depth, self.alpha, self.c = budget_s, max_depth, alpha, c
        self.max_nodes = max_nodes
        self.root = Node(0)
        #: nodes in the tree (each with a saved state), the root included
        self.tree_size = 0
        self.trace = trace
        self.rng = random.Random(seed)
        self.clock = Clock(clock_named(clock))
        self.progress = Progress(self.clock, on_event, should_stop)
        self.vocabulary = vocabulary
        #: the positions sampled in the nodes, drawn as exploration draws them
        self.positions = PositionPool(vocabulary.position_type)
        self.sampler = Sampler(world, self.rng, self.positions, vocabulary)
        self.counters: dict[str, int] = dict.fromkeys(
            (
                "iterations",
                "expansions",
                "failed_actions",
                "nodes",
                "saves",
                "frees",
                "options",
                "pruned",
            ),
            0,
        )
        self.max_tree_depth = 0
        #: the world, if it has geometry (positions are sampled only there)
        self.geo: GeometricWorld | None = world if isinstance(world, GeometricWorld) else None
        self.geometric = self.geo is not None
        #: a world without geometry hands over its whole state, so observations are complete
        self.complete = not self.geometric
        self.relevant: tuple[str, ...] = ()
        self.observed_names: frozenset[str] = frozenset()
        self.static_preds = static_predicates(kb.domain)
        #: bindings per action and static state, for nodes without samples
        self._bindings_cache: ByteBoundedCache[
            tuple[str, frozenset[Atom]], tuple[dict[str, str], ...]
        ] = ByteBoundedCache(CACHE_BYTES)
        #: the observed and static atoms of the nodes in the tree
        self._atoms: SharedSets[Atom] = SharedSets()
        #: ground preconditions per action and arguments without samples
        self._pre: ByteBoundedCache[tuple[str, tuple[str, ...]], tuple[tuple[Atom, bool], ...]] = (
            ByteBoundedCache(CACHE_BYTES)
        )
        self.reach = self._reach_predicate()
        self.nav_pruning = nav_pruning
        self.nav_actions = self._navigation_actions()

    # --- setup -----------------------------------------------------------------------------
    def _navigation_actions(self) -> dict[str, tuple[int, int]]:
        """The navigation actions: the indexes of their (from, to) parameters, by name."""
        out: dict[str, tuple[int, int]] = {}
        for action in self.kb.domain.actions:  # in domain order
            slots = self.vocabulary.navigation_indexes(action)
            if slots is not None:
                out[action.name] = slots
        return out

    def _reach_predicate(self) -> tuple[str, str] | None:
        """(the reach predicate, robot) if the KB has the scene's binary reach predicate over
        (target, robot), else None."""
        domain = self.kb.domain
        reach = self.vocabulary.reach_predicate
        if not self.geometric or not domain.has_predicate(reach):
            return None
        pred = domain.predicate(reach)
        if pred.arity != 2:
            return None
        robots = self.kb.objects_of_type(pred.params[1].type)
        return (reach, robots[0]) if robots else None

    def _measure_root(self, root_state: int) -> None:
        """Fix the candidate arguments and the names observed in every node (measured in the
        saved `root_state`, which the world is left in)."""
        entities = goal_entities(self.goal)
        constants = {name for name, _ in self.kb.domain.constants}
        near = relevant_objects(self.world, root_state, self.kb, entities, CLOSEBY_RADIUS)
        self.relevant = tuple(sorted(set(near) | constants))
        if self.complete:
            self.observed_names = frozenset(name for name, _ in self.kb.all_objects())
        else:
            self.observed_names = frozenset(
                set(self.relevant) | set(self.kb.position_index) | constants
            )

    # --- measuring in a node ---------------------------------------------------------------
    def _holds(self, node: Node, atom: Atom, positive: bool) -> bool:
        """Truth of a ground literal in `node`'s state: from its observed atoms if every name
        is observed there, else measured live (memoised). Before: the world is in `node`'s
        state."""
        if atom.predicate == "=":
            return (atom.args[0] == atom.args[1]) == positive
        names, samples = self.observed_names, node.sample_kind
        if self.complete or all(a in names or a in samples for a in atom.args):
            return (atom in node.observed) == positive
        value = node.live.get(atom)
        if value is None:
            try:
                value = self.world.holds(atom)
            except (KeyError, ValueError):
                value = False
            node.live[atom] = value
        return value == positive

    def _ground_preconditions(
        self, action: Action, args: tuple[str, ...]
    ) -> tuple[tuple[Atom, bool], ...]:
        """`action(args)`'s model preconditions as (atom, sign), memoised by name and args
        unless an argument is a sampled position (no other node asks for those again).

        Grounded here, not by `Action.ground`: its memo would keep every grounding of every
        node's samples, and hashes the whole action on every call."""
        key = (action.name, args)
        got = self._pre.get(key)
        if got is None:
            binding = action.binding(args)
            pre = action.preconditions
            got = tuple((lit.atom.substitute(binding), lit.positive) for lit in pre)
            if not any(a in self.positions for a in args):
                self._pre.put(key, got)
        return got

    def _feasible(self, node: Node, action: Action, args: tuple[str, ...]) -> bool:
        """True if every model precondition of `action(args)` holds in `node`'s state."""
        return all(
            self._holds(node, atom, positive)
            for atom, positive in self._ground_preconditions(action, args)
        )

    # --- position samples ----------------------------------------------------------------------
    def _position_params(self, action: Action) -> tuple[str, ...]:
        """Parameters sampled as fresh positions (only in a world with geometry)."""
        if not self.geometric:
            return ()
        domain = self.kb.domain
        return tuple(
            p.name for p in action.parameters if self.vocabulary.is_position_type(domain, p.type)
        )

    def _sample(self, kind: str) -> Position | None:
        """A fresh position of `kind` ("plain", or "reachable": the reach predicate holds for it
        now), made known to the world. Before: the world is in the node's state. Failed tries are
        forgotten."""
        tries = REACHABLE_TRIES if kind == "reachable" else 1
        for _ in range(tries):
            pos = sample_position(self.sampler, self.relevant, BBOX_INFLATION)
            if pos is None:
                return None
            if self.geo is not None:
                self.geo.add_position(pos)
            if kind == "plain" or self._reachable(pos):
                return pos
            self.positions.forget(pos.name)
            if self.geo is not None:  # never used: the world need not know it either
                self.geo.remove_position(pos.name)
        return None

    def _reachable(self, pos: Position) -> bool:
        assert self.reach is not None
        try:
            return self.world.holds(Atom(self.reach[0], (pos.name, self.reach[1])))
        except (KeyError, ValueError):
            return False

    def _draw_samples(self, node: Node) -> None:
        """The node's position samples: for each action with position parameters, 2 plain and
        (if the reach predicate exists) 2 reachable sets, one fresh position per parameter
        each."""
        kinds = ["plain"] * PLAIN_SAMPLES
        if self.reach is not None:
            kinds += ["reachable"] * REACHABLE_SAMPLES
        for action in self.kb.domain.actions:
            pos_params = self._position_params(action)
            if not pos_params:
                continue
            for kind in kinds:
                drawn = [self._sample(kind) for _ in pos_params]
                if all(p is not None for p in drawn):
                    names = tuple(p.name for p in drawn if p is not None)
                    node.samples.append((action.name, kind, names))
                    node.sample_kind.update(dict.fromkeys(names, kind))

    # --- options -----------------------------------------------------------------------------
    def _step(self, action: Action, binding: dict[str, str]) -> Step:
        args = tuple(binding[p.name] for p in action.parameters)
        cont = sample_continuous(self.rng, continuous_specs(self.world, action.name))
        return Step(action.name, args, cont)

    def _option(self, node: Node, action: Action, binding: dict[str, str]) -> Option:
        """The option for a feasible binding: infinite if it uses samples or continuous values."""
        step = self._step(action, binding)
        used = tuple(a for a in step.args if a in node.sample_kind)
        if used:
            return Option(step, node.sample_kind[used[0]], used)
        return Option(step, "continuous" if step.continuous else "finite")

    def _bindings(
        self,
        node: Node,
        kb: KnowledgeBase,
        relevant: tuple[str, ...],
        action: Action,
        fixed: dict[str, str],
    ) -> tuple[dict[str, str], ...]:
        """Bindings over `relevant` (the candidate arguments and the node's samples) that pass
        the static preconditions in the node, `kb` being the knowledge with its samples
        (cached per action and static state while there are no samples, as in a world without
        geometry)."""
        key = (action.name, node.static)
        cached = None if node.sample_kind or fixed else self._bindings_cache.get(key)
        if cached is not None:
            return cached
        it = candidate_bindings(kb, action, fixed, relevant, node.static)
        got = tuple(itertools.islice(it, MAX_BINDINGS))
        if not node.sample_kind and not fixed:
            self._bindings_cache.put(key, got)
        return got

    def _options(self, node: Node, kb: KnowledgeBase) -> list[Option]:
        """Every feasible option of `node`, `kb` being the knowledge with its samples (one copy
        per node, not per action). Before: the world is in `node`'s state, its samples are
        drawn and its atoms observed."""
        out: list[Option] = []
        relevant = tuple(sorted(set(self.relevant) | set(node.sample_kind)))
        for action in self.kb.domain.actions:
            pos_params = self._position_params(action)
            if pos_params:
                fixings = [
                    dict(zip(pos_params, names, strict=True))
                    for name, _, names in node.samples
                    if name == action.name
                ]
            else:
                fixings = [{}]
            for fixed in fixings:
                for b in self._bindings(node, kb, relevant, action, fixed):
                    args = tuple(b[p.name] for p in action.parameters)
                    if self._feasible(node, action, args):
                        out.append(self._option(node, action, b))
        if self.nav_pruning:
            out = self._prune_navigation(node, out)
        self.counters["options"] += len(out)
        return out

    def _prune_navigation(self, node: Node, options: list[Option]) -> list[Option]:
        """The authors' navigation pruning (digest §6), for the navigation actions: none after
        a navigation step; none to where the robot is; one per goal (the first in domain order,
        so nav-in-reach before nav-at)."""
        nav = self.nav_actions
        if not nav:
            return options
        if node.step is not None and node.step.action in nav:
            return [o for o in options if o.step.action not in nav]
        kept: list[Option] = []
        goals: set[str] = set()
        for o in options:
            slots = nav.get(o.step.action)
            if slots is not None:
                current, goal = o.step.args[slots[0]], o.step.args[slots[1]]
                if current == goal or goal in goals:
                    continue
                goals.add(goal)
            kept.append(o)
        return kept

    def _replacement(self, node: Node, used: Option) -> Option | None:
        """A fresh sample like the infinite option `used`: the same action and other
        arguments, fresh positions of the same kind and fresh continuous values; None if it is
        not feasible. Before: the world is in `node`'s state."""
        action = self.kb.domain.action(used.step.action)
        fresh: dict[str, str] = {}
        for name in used.positions:
            pos = self._sample(used.kind)
            if pos is None:
                return None
            fresh[name] = pos.name
        args = tuple(fresh.get(a, a) for a in used.step.args)
        if fresh and not self._feasible(node, action, args):
            return None
        binding = dict(zip((p.name for p in action.parameters), args, strict=True))
        step = self._step(action, binding)
        return Option(step, used.kind, tuple(fresh[n] for n in used.positions))

    # --- the tree ----------------------------------------------------------------------------
    def _save(self) -> int:
        self.counters["saves"] += 1
        return self.world.save()

    def _make_terminal(self, node: Node) -> None:
        """Mark the tree node `node` terminal: it leaves the tree (its parent counts it in
        `closed`), its saved state is freed, except the root's (the state the world is returned
        to at the end, freed last: see `_release`), and so are its atoms and its samples."""
        node.terminal = True
        for option in node.untried:
            self._forget(option.positions)
        for _, _, names in node.samples:
            self._forget(names)
        node.untried.clear()
        node.live.clear()
        node.samples.clear()
        node.sample_kind.clear()
        self._atoms.release(node.observed)
        self._atoms.release(node.static)
        node.observed = node.static = frozenset()
        parent = node.parent
        if parent is None:
            return
        parent.children.remove(node)
        parent.closed += 1
        self.tree_size -= 1
        if node.state_id is not None:
            self.world.free(node.state_id)
            self.counters["frees"] += 1
            node.state_id = None

    def _forget(self, names: Sequence[str]) -> None:
        """Drop sampled positions no option of the tree can use any more from the pool."""
        for name in names:
            self.positions.forget(name)

    def _make_room(self) -> None:
        """Prune least recently visited leaves (Powley et al.'s memory-bounded MCTS: recycle
        the stalest) until a new node fits under `max_nodes`. Before: the nodes the current
        iteration visited have `last` = the iteration; `max_nodes` > `max_depth`, so a leaf
        off the current path exists whenever the tree is full. After: `tree_size` <
        `max_nodes`."""
        while self.tree_size >= self.max_nodes:
            leaf = self._stalest_leaf()
            if leaf is None:  # every node is on the current path (not with max_nodes > depth)
                return
            self._make_terminal(leaf)
            self.counters["pruned"] += 1

    def _stalest_leaf(self) -> Node | None:
        """The leaf (no children in the tree, not the root) visited longest ago and not in
        the current iteration, the first created of equals; None if there is none."""
        now = self.counters["iterations"]
        best: Node | None = None
        for n in self._nodes(self.root):
            if n.children or n.parent is None or n.last >= now:
                continue
            if best is None or (n.last, n.index) < (best.last, best.index):
                best = n
        return best

    def _open(self, node: Node) -> None:
        """Draw a new non-terminal node's samples, observe it, list its options.
        Before: the world is in its state."""
        with self.clock.timed("sample_feasible"):
            self._draw_samples(node)
        with self.clock.timed("observe"):
            kb = self.positions.add_to(self.kb, node.sample_kind)
            node.observed = self._atoms.intern(observe_state(self.world, kb, self.relevant))
            static = frozenset(a for a in node.observed if a.predicate in self.static_preds)
            node.static = self._atoms.intern(static)
        with self.clock.timed("sample_feasible"):
            node.untried = self._options(node, kb)

    def _expand(self, node: Node) -> Node:
        """Execute a random untried option of `node` and return the new child.

        Before: `node` is not terminal and has untried options. After: the world is in the
        child's state (or wherever a failed action left it); the child is terminal, or has a
        saved state and its options."""
        option = node.untried.pop(self.rng.randrange(len(node.untried)))
        assert node.state_id is not None
        self.world.restore(node.state_id)
        if option.infinite:
            with self.clock.timed("sample_feasible"):
                fresh = self._replacement(node, option)
            if fresh is not None:
                node.untried.append(fresh)
        work_kb = self.positions.add_to(self.kb, option.positions)
        with self.clock.timed("execution"):
            report = execute_step(
                self.world, work_kb, option.step.pddl, dict(option.step.continuous)
            )
        self.counters["expansions"] += 1
        child = Node(node.depth + 1, self.counters["nodes"], option.step, node)
        child.last = self.counters["iterations"]
        self.counters["nodes"] += 1
        self.max_tree_depth = max(self.max_tree_depth, child.depth)
        if not report.success:
            self.counters["failed_actions"] += 1
            child.failed = child.terminal = True
            node.closed += 1
            return child
        child.goal = goal_holds(self.world, self.goal)
        if child.goal or child.depth >= self.max_depth:
            child.terminal = True
            node.closed += 1
            return child
        self._make_room()
        node.children.append(child)
        self.tree_size += 1
        child.state_id = self._save()
        self._open(child)
        return child

    def _uct(self, parent: Node, child: Node) -> float:
        if child.terminal:
            return -math.inf
        exploit = child.wins / child.visits
        return exploit + self.c * math.sqrt(math.log(parent.visits) / child.visits)

    def _select(self, node: Node) -> Node:
        """The child of `node` with the best UCT score (the first of equals)."""
        best = node.children[0]
        best_score = self._uct(node, best)
        for child in node.children[1:]:
            score = self._uct(node, child)
            if score > best_score:
                best, best_score = child, score
        return best

    def _decide(self, node: Node) -> tuple[str, Visit]:
        """ "expand", "select" or "exhausted" for the visit of `node` just counted, and the
        record of what the widening law saw. Every child in the tree is non-terminal, the
        others are counted in `closed`."""
        all_terminal = not node.children
        n_children = len(node.children) + node.closed
        law = widening_expands(node.visits, self.alpha)
        expand = bool(node.untried) and (not n_children or all_terminal or law)
        visit = Visit(
            node.depth,
            node.index,
            node.visits,
            len(node.untried),
            n_children,
            bool(n_children) and all_terminal,
            expand,
            node.step,
        )
        if expand:
            return "expand", visit
        return ("exhausted" if all_terminal else "select"), visit

    def _iterate(self, root: Node) -> tuple[Node, list[Node]] | None:
        """One descent from the root to a terminal node, then back-propagation.

        Returns (terminal node, path) or None if the budget ran out mid-way."""
        node, path = root, [root]
        while True:
            self.progress.check_stop()
            if self.clock.elapsed() >= self.budget_s:
                return None
            node.visits += 1
            node.last = self.counters["iterations"]
            if node.terminal:
                break
            with self.clock.timed("check_expanding"):
                decision, visit = self._decide(node)
            if decision == "exhausted":
                self._make_terminal(node)
            elif decision == "expand":
                with self.clock.timed("expand"):
                    node = self._expand(node)
                visit = replace(visit, expanded_step=node.step)
            else:
                with self.clock.timed("select_child"):
                    node = self._select(node)
            if self.trace is not None:
                self.trace(visit)
            if decision == "exhausted":
                break
            path.append(node)
        reward = 1.0 if node.goal else 0.0
        for n in path:
            n.wins += reward
        return node, path

    def _nodes(self, root: Node) -> Iterator[Node]:
        stack = [root]
        while stack:
            n = stack.pop()
            yield n
            stack.extend(n.children)

    def _release(self, root: Node) -> None:
        """Restore the root state, then free every saved state of the tree (only nodes in the
        tree have one)."""
        if root.state_id is not None:
            self.world.restore(root.state_id)
        for n in self._nodes(root):
            if n.state_id is not None:
                self.world.free(n.state_id)
                self.counters["frees"] += 1
                n.state_id = None

    def run(self) -> MCTSResult:
        """The search. After: the world is in its initial state and no saved state is left."""
        sim0 = self.world.sim_time_s
        root_state = self._save()
        root = self.root = Node(0, state_id=root_state)
        self.counters["nodes"] = 1
        self.tree_size = 1
        success: Node | None = None
        reason = "budget"
        try:
            self._measure_root(root_state)
            if goal_holds(self.world, self.goal):
                root.goal = True
                success, reason = root, "goal"
            else:
                self._open(root)
            while success is None and self.clock.elapsed() < self.budget_s:
                if root.terminal:
                    reason = "exhausted"
                    break
                got = self._iterate(root)
                if got is None:
                    break
                self.counters["iterations"] += 1
                if got[0].goal:
                    success, reason = got[0], "goal"
                elif self.counters["iterations"] % PROGRESS_EVERY == 0:
                    self.progress.emit("mcts", phase="MCTS", n=self.counters["iterations"])
            elapsed = self.clock.elapsed()
        finally:
            self._release(root)
        sim = self.world.sim_time_s - sim0
        result = MCTSResult(
            success is not None,
            elapsed,
            self.counters["iterations"],
            self.counters["expansions"],
            sim,
            self.max_tree_depth,
            success.path() if success is not None else [],
            self._metrics(elapsed),
            reason,
        )
        self.progress.emit("mcts_finished", success=result.success, n=result.iterations)
        log.info(
            "MCTS %s after %.2f s, %d iterations, %d expansions",
            "succeeded" if result.success else f"stopped ({reason})",
            elapsed,
            result.iterations,
            result.expansions,
        )
        return result

    def _metrics(self, elapsed: float) -> dict[str, float | int]:
        out: dict[str, float | int] = dict(self.counters)
        out["max_tree_depth"] = self.max_tree_depth
        out["time_s"] = round(elapsed, 4)
        for name, t in sorted(self.clock.timers.items()):
            out[f"t_{name}"] = round(t, 4)
        return out


def run_mcts(
    kb: KnowledgeBase,
    world: World,
    goal: Sequence[Literal],
    *,
    budget_s: float,
    seed: int,
    max_depth: int = 16,
    alpha: float = 0.6,
    c: float = math.sqrt(2),
    on_event: EventSink | None = None,
    should_stop: Callable[[], bool] | None = None,
    trace: Callable[[Visit], None] | None = None,
    nav_pruning: bool = True,
    vocabulary: SceneVocabulary,
    clock: str = DEFAULT_CLOCK,
    max_nodes: int | None = None,
) -> MCTSResult:
    """Search for a sequence of basic actions that reaches `goal` from the world's current state.

    Before: the world is in the state to search from. After: the world is back in that state,
    every state the search saved is freed, `kb` is unchanged (MCTS never extends the domain).
    Same inputs and seed, same result (up to where the time budget cuts the search). `trace`,
    if given, sees every expand-or-select decision. `nav_pruning` applies the authors'
    navigation rules (see `_prune_navigation`; no effect on domains without `vocabulary`'s
    navigation parameters). `clock` names what `budget_s` counts (`context.CLOCKS`).
    `max_nodes` (default `MAX_NODES`, or `MAX_NODES_WITHOUT_GEOMETRY` for a world without
    geometry, read at the call) bounds the nodes the tree holds, each with a saved state; it
    must exceed `max_depth`, so a whole descent fits. Until the tree is
    full the search is the same whatever the bound; beyond, leaves are pruned (the counter
    `pruned` says how many). Raises Cancelled if `should_stop` says so."""
    if max_depth < 1:
        raise ValueError(f"max_depth must be at least 1, got {max_depth}")
    cap = max_nodes
    if cap is None:
        cap = MAX_NODES if isinstance(world, GeometricWorld) else MAX_NODES_WITHOUT_GEOMETRY
    if cap <= max_depth:
        raise ValueError(f"max_nodes must exceed max_depth ({max_depth}), got {cap}")
    t0 = time.perf_counter()
    search = _Search(
        kb,
        world,
        tuple(goal),
        budget_s=budget_s,
        seed=seed,
        max_depth=max_depth,
        alpha=alpha,
        c=c,
        on_event=on_event,
        should_stop=should_stop,
        trace=trace,
        nav_pruning=nav_pruning,
        vocabulary=vocabulary,
        clock=clock,
        max_nodes=cap,
    )
    try:
        return search.run()
    except Cancelled:
        log.info("MCTS cancelled after %.2f s", time.perf_counter() - t0)
        raise


__all__ = ["MCTSResult", "Node", "Option", "Visit", "run_mcts", "widening_expands"]


def search_mcts(setup: GoalRunSetup, runlog: GoalRunLog) -> GoalOutcome:
    """The MCTS baseline's runner: search for a goal planning did not reach, from the
    initial state, with depth 4 * l_max (16 or 24 as in the paper). It never extends the
    knowledge: `reached_by_search` or `not_learned`, with the knowledge as it was."""
    request, case = setup.request, setup.case
    setup.world.restore(setup.initial)
    res = run_mcts(
        setup.kb,
        setup.world,
        request.goal,
        budget_s=request.budget_s,
        seed=request.seed,
        max_depth=4 * request.l_max,
        on_event=setup.on_event,
        should_stop=setup.should_stop,
        vocabulary=scene_vocabulary(setup.kb),
        clock=request.clock,
    )
    runlog.set_metrics({k: v for k, v in res.metrics.items() if k != "time_s"})
    runlog.set_metrics({"search_time_s": round(res.time_s, 4)})
    sequence = [str(s) for s in res.sequence]
    if res.success:
        runlog.set_metrics({"time_to_success_s": round(res.time_s, 4)})
        msg = f"case {case}: MCTS reached the goal in {len(sequence)} steps"
        return GoalOutcome(
            JobOutcome.REACHED_BY_SEARCH,
            setup.knowledge,
            message=msg,
            sequence=sequence,
            reached=True,
        )
    msg = f"case {case}: MCTS did not reach the goal ({res.stop_reason}, {res.time_s:.0f} s)"
    return GoalOutcome(JobOutcome.NOT_LEARNED, setup.knowledge, message=msg)
