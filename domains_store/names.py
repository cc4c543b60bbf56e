"""Checked names: the only strings that may become PDDL identifiers."""

from __future__ import annotations

import re

#: PDDL names: a letter, then letters, digits, '-' or '_'. Lower case only, because PDDL is
#: case-insensitive and we normalise everything we read to lower case. (The API's schema and
#: routes check this pattern too.)
NAME_PATTERN = r"^[a-z][a-z0-9_\-]{0,99}$"
_NAME = re.compile(NAME_PATTERN)
_VARIABLE = re.compile(r"^\?[a-z][a-z0-9_\-]{0,99}$")


class InvalidName(ValueError):
    """A string that is not a legal PDDL name was about to enter the model."""


def check_name(name: str, what: str = "name") -> str:
    """Return `name` unchanged if it is a legal PDDL name; raise InvalidName otherwise."""
    if not isinstance(name, str) or not _NAME.match(name):
        raise InvalidName(f"invalid {what} {name!r}: use a letter then letters, digits, '-', '_'")
    return name


def check_variable(name: str, what: str = "variable") -> str:
    """Return `name` if it is a legal PDDL variable (`?x`); raise InvalidName otherwise."""
    if not isinstance(name, str) or not _VARIABLE.match(name):
        raise InvalidName(f"invalid {what} {name!r}: a variable is '?' followed by a name")
    return name


def is_name(name: str) -> bool:
    """True if `name` is a legal PDDL name."""
    return isinstance(name, str) and bool(_NAME.match(name))


def is_variable(term: str) -> bool:
    """True if `term` is a variable (`?x`) rather than an object name."""
    return term.startswith("?")
