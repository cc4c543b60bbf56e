"""Two versions side by side: the structured changes per kind (`domains_store.db.diff`) and
the rendered PDDL aligned line by line, long unchanged stretches folded."""

from __future__ import annotations

import difflib
from dataclasses import dataclass
from typing import Any

from domains_store.db.diff import KINDS, changes
from domains_store.model import KnowledgeBase
from domains_store.pddl_render import render_knowledge

#: unchanged lines kept around a change; longer unchanged stretches are folded
CONTEXT = 3


@dataclass(frozen=True)
class Side:
    """One half of a row: line number and text, or nothing (the other side's line is new)."""

    number: int | None
    text: str
    state: str  # same | removed | added | empty


@dataclass(frozen=True)
class Row:
    left: Side
    right: Side
    folded: int = 0  # > 0: a fold standing for this many unchanged lines


@dataclass(frozen=True)
class KindChanges:
    kind: str
    added: tuple[str, ...]
    removed: tuple[str, ...]
    changed: tuple[tuple[str, tuple[str, ...]], ...]  # (name, fields)


_EMPTY = Side(None, "", "empty")


def side_by_side(old: str, new: str, context: int = CONTEXT) -> list[Row]:
    """Rows pairing the lines of `old` and `new`; changed blocks pair removed with added lines
    (extra lines stand beside empty ones)."""
    a, b = old.splitlines(), new.splitlines()
    rows: list[Row] = []
    opcodes = difflib.SequenceMatcher(None, a, b, autojunk=False).get_opcodes()
    for n, (tag, i1, i2, j1, j2) in enumerate(opcodes):
        if tag == "equal":
            keep_head = context if n > 0 else 0
            keep_tail = context if n < len(opcodes) - 1 else 0
            length = i2 - i1
            if length <= keep_head + keep_tail + 1:
                spans = [(i1, i2)]
                fold = 0
            else:
                spans = [(i1, i1 + keep_head), (i2 - keep_tail, i2)]
                fold = length - keep_head - keep_tail
            for k, (s, e) in enumerate(spans):
                if k == 1 and fold:
                    rows.append(Row(_EMPTY, _EMPTY, folded=fold))
                for i in range(s, e):
                    j = j1 + (i - i1)
                    rows.append(Row(Side(i + 1, a[i], "same"), Side(j + 1, b[j], "same")))
            continue
        left = [Side(i + 1, a[i], "removed") for i in range(i1, i2)]
        right = [Side(j + 1, b[j], "added") for j in range(j1, j2)]
        for k in range(max(len(left), len(right))):
            rows.append(
                Row(left[k] if k < len(left) else _EMPTY, right[k] if k < len(right) else _EMPTY)
            )
    return rows


def kind_changes(ch: dict[str, Any]) -> list[KindChanges]:
    """The structured changes, one entry per kind that differs, in `KINDS` order."""
    out = []
    for kind in KINDS:
        entry = ch.get(kind)
        if not entry:
            continue
        out.append(
            KindChanges(
                kind=kind.replace("_", "-"),
                added=tuple(entry.get("added", ())),
                removed=tuple(entry.get("removed", ())),
                changed=tuple(
                    (str(c["name"]), tuple(c.get("fields", ()))) for c in entry.get("changed", ())
                ),
            )
        )
    return out


@dataclass(frozen=True)
class DiffView:
    summary: tuple[str, ...]
    kinds: tuple[KindChanges, ...]
    rows: tuple[Row, ...]
    added_lines: int
    removed_lines: int


def diff_view(old: KnowledgeBase, new: KnowledgeBase) -> DiffView:
    """Everything the diff page shows for versions `old` -> `new`."""
    ch = changes(old, new)
    rows = side_by_side(render_knowledge(old), render_knowledge(new))
    return DiffView(
        summary=tuple(ch.get("summary", ())),
        kinds=tuple(kind_changes(ch)),
        rows=tuple(rows),
        added_lines=sum(1 for r in rows if r.right.state == "added"),
        removed_lines=sum(1 for r in rows if r.left.state == "removed"),
    )
