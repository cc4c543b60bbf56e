"""The physics-free world: a ground-truth PDDL domain executed on a set of atoms."""

from __future__ import annotations

from collections.abc import Mapping, Sequence

from domains_store.model import Atom, Domain, HiddenValue, Position, Problem
from workers.world import Arg, ContinuousParam, ExecResult


class SymbolicWorld:
    """Executes actions of a ground-truth domain, from a problem's initial state.

    The ground truth plays the part physics plays in simulation: an action runs only if all of
    its true preconditions hold, and then changes the state by its true effects (deletes first,
    then adds). The robot's own, possibly damaged, domain is not consulted.
    """

    name = "pddl"

    def __init__(self, truth: Domain, problem: Problem) -> None:
        self.truth = truth
        self.problem = problem
        self._objects = dict(problem.objects)
        for c, t in truth.constants:
            self._objects.setdefault(c, (t,))
        self._state: frozenset[Atom] = frozenset(problem.init)
        self._saved: dict[int, frozenset[Atom]] = {}
        self._next_id = 0
        self.steps = 0

    def save(self) -> int:
        """Remember the current state; returns its id."""
        self._next_id += 1
        self._saved[self._next_id] = self._state
        return self._next_id

    def restore(self, state_id: int) -> None:
        """Return to a saved state; KeyError if the id is unknown or freed."""
        self._state = self._saved[state_id]

    def free(self, state_id: int) -> None:
        """Forget a saved state."""
        self._saved.pop(state_id, None)

    def execute(
        self, action: str, args: Sequence[Arg], continuous: Mapping[str, HiddenValue] | None = None
    ) -> ExecResult:
        """Run `action(args)` under the ground truth.

        Before: nothing. After: on success the state has the action's effects; on failure
        (unknown action, wrong arguments, an unmet precondition) the state is unchanged and
        the result names the reason and the first unmet precondition."""
        self.steps += 1
        if not self.truth.has_action(action):
            return ExecResult(False, f"unknown action {action}")
        schema = self.truth.action(action)
        names = tuple(a.name if isinstance(a, Position) else str(a) for a in args)
        if len(names) != len(schema.parameters):
            return ExecResult(
                False, f"{action} takes {len(schema.parameters)} arguments, got {len(names)}"
            )
        h = self.truth.hierarchy
        for p, obj in zip(schema.parameters, names, strict=True):
            types = self._objects.get(obj)
            if types is None:
                return ExecResult(False, f"unknown object {obj}")
            if not any(h.known(t) and h.is_subtype(t, p.type) for t in types):
                return ExecResult(False, f"{obj} is not a {p.type}")
        ground = schema.ground(names)
        unmet = ground.unmet(self._state)
        if unmet:
            return ExecResult(False, f"precondition {unmet[0]} does not hold", unmet[0])
        self._state = ground.apply(self._state)
        return ExecResult(True)

    def holds(self, atom: Atom) -> bool:
        """Truth of a ground atom now (closed world)."""
        if atom.predicate == "=":
            return atom.args[0] == atom.args[1]
        return atom in self._state

    def state(self, atoms: Sequence[Atom] | None = None) -> frozenset[Atom]:
        """All true atoms, or those of `atoms` that are true."""
        if atoms is None:
            return self._state
        return frozenset(a for a in atoms if a in self._state)

    def objects_near(self, entities: Sequence[str], radius: float) -> tuple[str, ...]:
        """Without geometry every object counts as near (as in the authors' PDDL benchmark)."""
        return tuple(sorted(self._objects))

    def continuous_parameters(self, action: str) -> tuple[ContinuousParam, ...]:
        """A PDDL action has no parameters the planner does not see."""
        return ()

    @property
    def sim_time_s(self) -> float:
        """Without physics no simulated time passes."""
        return 0.0

    def close(self) -> None:
        self._saved.clear()
