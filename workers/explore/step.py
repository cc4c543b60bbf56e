"""One step of an explored sequence: an action, its PDDL arguments and its continuous values."""

from __future__ import annotations

from dataclasses import dataclass

from domains_store.model import HiddenValue


@dataclass(frozen=True, order=True)
class Step:
    """One action of a sequence: the action, its PDDL arguments, and continuous values."""

    action: str
    args: tuple[str, ...]
    continuous: tuple[tuple[str, HiddenValue], ...] = ()

    def __str__(self) -> str:
        extra = "".join(f" {k}={v}" for k, v in self.continuous)
        return "(" + " ".join((self.action, *self.args)) + ")" + extra

    @property
    def pddl(self) -> tuple[str, ...]:
        return (self.action, *self.args)
