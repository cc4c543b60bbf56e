"""SAS+ encoding of a ground task for Fast Downward's search binary.

Each fluent atom is a binary variable (value 0: true, 1: false). The variable and operator
sections depend only on the grounding (and on whether costs count), so they are rendered once
and reused; a call adds only the initial state and the goal. Without a cost metric the file
says so and Fast Downward counts every operator as 1.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

from workers.planning.grounding import GroundTask


@dataclass(frozen=True)
class SASTemplate:
    """The call-independent parts of a SAS file for one ground task."""

    head: str
    operators: str


def _atom_text(atom: object) -> str:
    # FD only echoes these names; keep them free of characters its parser splits on.
    return str(atom).replace(" ", "_")


@functools.lru_cache(maxsize=64)
def sas_template(task: GroundTask, use_costs: bool = False) -> SASTemplate:
    """Render the variables and operators of `task` (memoised per ground task); with
    `use_costs` the operators carry their costs and the metric is total cost."""
    parts = [
        f"begin_version\n3\nend_version\nbegin_metric\n{int(use_costs)}\nend_metric\n",
        f"{len(task.atoms)}\n",
    ]
    for i, atom in enumerate(task.atoms):
        name = _atom_text(atom)
        parts.append(
            f"begin_variable\nvar{i}\n-1\n2\nAtom {name}\nNegatedAtom {name}\nend_variable\n"
        )
    parts.append("0\n")  # no mutex groups
    head = "".join(parts)
    ops: list[str] = []
    for op in task.operators:
        pre = {i: 0 for i in op.pre_pos}
        pre.update({i: 1 for i in op.pre_neg})
        effects = {i: 0 for i in op.add}
        effects.update({i: 1 for i in op.delete})
        prevail = [(v, val) for v, val in sorted(pre.items()) if v not in effects]
        eff_lines = []
        for v, post in sorted(effects.items()):
            pre_val = pre.get(v, -1)
            if pre_val == post:
                prevail.append((v, post))
                continue
            eff_lines.append(f"0 {v} {pre_val} {post}")
        if not eff_lines:
            continue  # changes nothing (e.g. move from a room to itself); FD rejects these
        prevail.sort()
        name = " ".join((op.name, *op.args))
        ops.append(
            "begin_operator\n"
            f"{name}\n{len(prevail)}\n"
            + "".join(f"{v} {val}\n" for v, val in prevail)
            + f"{len(eff_lines)}\n"
            + "".join(f"{e}\n" for e in eff_lines)
            + f"{op.cost if use_costs else 1}\nend_operator\n"
        )
    return SASTemplate(head, f"{len(ops)}\n" + "".join(ops) + "0\n")  # 0: no axioms


def sas_text(template: SASTemplate, init_true: list[bool], goal: list[tuple[int, int]]) -> str:
    """A complete SAS file: `init_true[i]` is the truth of atom i; `goal` lists (var, value)."""
    state = "".join("0\n" if t else "1\n" for t in init_true)
    goal_lines = "".join(f"{v} {val}\n" for v, val in goal)
    return (
        template.head
        + f"begin_state\n{state}end_state\n"
        + f"begin_goal\n{len(goal)}\n{goal_lines}end_goal\n"
        + template.operators
    )
