"""A scene's vocabulary: the names of its domain that the generic exploration treats specially.

Exploration samples positions rather than enumerating them, prunes navigation, samples
positions the arm can reach, leaves some skills out of its key actions, does not plan with
what it observed of some predicates and restricts precondition discovery to others. Which type,
actions and predicates those are is the scene's business: each scene's `scene.yaml` says so
under `vocabulary:`, and exploration gets it in its configuration. Nothing here is required
of a domain: one without the position type, the navigation parameters or the reach predicate
simply has no positions, navigation or reach sampling.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Any, ClassVar

from pydantic import ConfigDict

from domains_store.model import Action, Domain


@dataclass(frozen=True, kw_only=True)
class SceneVocabulary:
    """The names exploration needs to know of a scene's domain.

    Every field is required: the defaults live in one place, `conventions` (a scene.yaml's
    `vocabulary:` block is read through it), so code that forgets to pass a vocabulary fails
    instead of exploring with somebody else's names.
    """

    #: a misspelt name in `scene.yaml` is an error, not a silent default
    __pydantic_config__: ClassVar[ConfigDict] = ConfigDict(extra="forbid")

    #: the type of named 3-D positions (and its sub-types): sampled, never enumerated
    position_type: str
    #: a basic action with both parameters moves the robot: (where from, where to)
    navigation_parameters: tuple[str, str]
    #: the binary predicate (target, robot) that holds when a target is within the arm's reach
    reach_predicate: str
    #: skills the deny-listing variants (OA, ONA, OFL, OD) never sample as key actions
    denylist: tuple[str, ...]
    #: predicates the robot does not measure when it observes (`in-reach`): it knows them
    #: from its own actions, as the domain says (a navigation forgets every other reach);
    #: their deletes are not verified in execution (the world may still have what was forgotten)
    volatile_predicates: tuple[str, ...]
    #: predicates precondition discovery may consider (empty: all)
    discovery_predicates: tuple[str, ...]
    #: the binary predicate (container, contained) that holds when one object's box lies in
    #: another's (`inside`): a goal of it is feasible only for an object that fits as it stands
    #: (practice proposes no other); empty: none
    containment_predicate: str = ""

    @classmethod
    def conventions(cls, **given: Any) -> SceneVocabulary:
        """The vocabulary with `given` fields, the others the conventions of the authors'
        domains (digest §6: positions are of type `position`, a navigation is a basic action
        with `?current_pos` and `?goal_pos` parameters, reach is `in-reach`; they apply only
        where a domain has them) and empty lists (nothing deny-listed, volatile or restricted).
        A scene that declares no vocabulary gets this."""
        return cls(**{**_CONVENTIONS, **given})

    def is_position_type(self, domain: Domain, type_name: str) -> bool:
        """True if `type_name` is the position type or one of its sub-types in `domain`."""
        h = domain.hierarchy
        pos = self.position_type
        return h.known(pos) and h.known(type_name) and h.is_subtype(type_name, pos)

    def navigation_actions(self, domain: Domain) -> frozenset[str]:
        """The basic actions of `domain` that move the robot."""
        return _navigation_actions(domain, self.navigation_parameters)

    def navigation_indexes(self, action: Action) -> tuple[int, int] | None:
        """Where `action`'s (from, to) navigation parameters are, or None if it is not a
        navigation."""
        names = [p.name for p in action.parameters]
        origin, target = self.navigation_parameters
        if origin not in names or target not in names:
            return None
        return names.index(origin), names.index(target)


@functools.lru_cache(maxsize=256)
def _navigation_actions(domain: Domain, parameters: tuple[str, str]) -> frozenset[str]:
    return frozenset(
        a.name for a in domain.actions if set(parameters) <= {p.name for p in a.parameters}
    )


#: the fields of `SceneVocabulary.conventions` that a scene does not give
_CONVENTIONS: dict[str, Any] = {
    "position_type": "position",
    "navigation_parameters": ("?current_pos", "?goal_pos"),
    "reach_predicate": "in-reach",
    "denylist": (),
    "volatile_predicates": (),
    "discovery_predicates": (),
    "containment_predicate": "",
}

#: the vocabulary of a scene that declares none (and of domains outside the catalog)
DEFAULT_VOCABULARY = SceneVocabulary.conventions()
