"""One table of methods (`domains_store.methods`): the API's schema, the explorer's presets and
the runners all follow it."""

from __future__ import annotations

import typing

import pytest

from app.schemas import GoalIn
from domains_store.methods import DEFAULT_METHOD, METHOD_NAMES, METHODS, get_method
from scenarios.vocabulary import DEFAULT_VOCABULARY
from workers.explore.config import PRESETS, preset
from workers.explore.goal_run import explore_goal
from workers.explore.methods import method_runner


def test_the_schema_accepts_exactly_the_table() -> None:
    annotation = GoalIn.model_fields["method"].annotation
    assert typing.get_args(annotation) == METHOD_NAMES
    assert GoalIn.model_fields["method"].default == DEFAULT_METHOD


def test_every_method_has_a_runner_and_every_variant_a_preset() -> None:
    assert set(PRESETS) == {n for n, s in METHODS.items() if s.explores}
    for name, spec in METHODS.items():
        runner = method_runner(name)
        assert callable(runner)
        # the exploration variants share one runner; a search baseline has its own
        assert (runner is explore_goal) == spec.explores, name
        if spec.explores:
            assert (
                preset(name, vocabulary=DEFAULT_VOCABULARY).use_demonstration
                == spec.use_demonstration
            )


def test_names_are_case_blind_and_unknown_ones_named() -> None:
    assert get_method("ofl") is METHODS["OFL"]
    with pytest.raises(KeyError, match="known: OA, ONA, OFL, OFLA, OD, MCTS"):
        get_method("xyz")
    with pytest.raises(KeyError):
        method_runner("xyz")
