"""Exploration settings and the presets of the paper's variants (the exploration methods of
`domains_store.methods`)."""

from __future__ import annotations

import enum
from dataclasses import dataclass, field, replace

from domains_store.defaults import DEFAULT_BUDGET_S, DEFAULT_CLOCK, DEFAULT_L_MAX
from domains_store.methods import METHODS, MethodSpec
from scenarios.vocabulary import SceneVocabulary


class LengthStrategy(enum.StrEnum):
    """How Algorithm 1 picks the number of key actions of the next sample."""

    ALTERNATING = "alternating"  # s1: 1, 2, ..., l_max, 1, 2, ...
    INCREASING = "increasing"  # s2: each length for budget / l_max seconds
    FULL = "full"  # s3: always l_max


@dataclass(frozen=True)
class ExplorerConfig:
    """Every knob of the exploration, with the values of the authors' configuration; the
    scene's `vocabulary` has no default (a keyword every configuration is made with)."""

    budget_s: float = DEFAULT_BUDGET_S
    l_min: int = 1
    l_max: int = DEFAULT_L_MAX
    strategy: LengthStrategy = LengthStrategy.FULL
    #: skills never sampled as key actions (completion adds them where they are needed)
    denylist: tuple[str, ...] = ()
    #: never sample the scene's deny-listed skills (`vocabulary.denylist`) as key actions either
    deny_scene_skills: bool = False
    #: the scene's names for positions, navigation, reach, and its predicate lists
    vocabulary: SceneVocabulary = field(kw_only=True)
    use_demonstration: bool = False
    radii: tuple[float, ...] = (0.1, 1.0)
    time_proportion_prepend: float = 0.8
    time_proportion_generalize: float = 0.8
    time_proportion_demo: float = 0.8
    max_failed_samples: int = 50
    bbox_inflation: float = 0.1
    #: a length whose samples were all duplicates this many iterations in a row is exhausted
    exhausted_after: int = 3
    #: a phase whose samples all ended at an already-failed prefix this many times in a row
    #: is stuck (nothing new is being tried) and is left
    stuck_after: int = 25
    #: radius for the initial-state measurement around the goal entities
    measure_radius: float = 1.0
    planner_timeout_s: float = 10.0
    #: in generalization, the chance of reusing a learned position instead of a fresh sample
    reuse_learned_position: float = 0.5
    #: chance that a sampled position is drawn at a goal entity rather than any relevant one
    #: (0 is the paper's uniform choice)
    goal_position_bias: float = 0.5
    #: chance that a key action's objects are drawn among the bindings that name a goal entity
    #: (when there are such), rather than among all; with many relevant objects (the 1 m
    #: phase: nearly everything on the table) the goal's own objects are otherwise rarely
    #: drawn (0 is the paper's uniform choice)
    goal_object_bias: float = 0.5
    #: chance that a sample keeps the key actions of an earlier one up to a state it reached
    #: that differs symbolically from the start (the lid off the container) and draws only the
    #: rest; the execution cache restores that state instead of re-running it (0: the
    #: paper's independent samples)
    prefix_reuse: float = 0.5
    #: a phase (but the last) in which this many samples, or `unproductive_share` of its
    #: budget, gave no sequence to execute yields to the next phase (a prior whose learned
    #: action fits nothing here must not eat the budget)
    unproductive_samples: int = 300
    unproductive_share: float = 0.2
    #: a phase that reuses knowledge (generalization, case C2's prepend) whose executed samples
    #: reached the goal none of this many times yields: the prior does not fit here
    futile_runs: int = 40
    #: generalization first executes at most this many plans of the relaxed knowledge as
    #: they are, taking back after each failure the roles it relied on
    generalize_plans: int = 8
    #: generalization lets an object play a part another played only if their boxes' extents
    #: are within this factor (0: any object, as in a world without geometry)
    role_size_ratio: float = 3.0
    #: long work sends a progress event at least this often (seconds)
    event_interval_s: float = 2.0
    refine: bool = True
    #: what `budget_s` counts: "wall", "cpu" or "work" seconds (`context.CLOCKS`); the phase
    #: split, ONA's length slots and the yield rules count on the same clock
    clock: str = DEFAULT_CLOCK
    #: plan each key action's fill from the state observed after executing what precedes it
    #: (False: the paper's open-loop Algorithm 2, from the model's prediction)
    closed_loop: bool = True
    extra: dict[str, float] = field(default_factory=dict, compare=False)

    def key_action_denylist(self) -> frozenset[str]:
        """The skills never sampled as key actions: `denylist`, plus the scene's with
        `deny_scene_skills`."""
        scene = self.vocabulary.denylist if self.deny_scene_skills else ()
        return frozenset((*self.denylist, *scene))

    def with_lengths(self, l_max: int) -> ExplorerConfig:
        """The same variant with maximum sequence length `l_max`."""
        l_min = l_max if self.strategy is LengthStrategy.FULL else min(self.l_min, l_max)
        return replace(self, l_max=l_max, l_min=l_min)


def _preset(spec: MethodSpec, vocabulary: SceneVocabulary) -> ExplorerConfig:
    """The explorer's configuration of exploration variant `spec` in a scene of `vocabulary`."""
    return ExplorerConfig(
        strategy=LengthStrategy(spec.strategy),
        l_min=spec.l_min,
        deny_scene_skills=spec.deny_scene_skills,
        use_demonstration=spec.use_demonstration,
        vocabulary=vocabulary,
    )


#: the exploration variants, from the method table (`preset` makes their configurations)
PRESETS: dict[str, MethodSpec] = {name: spec for name, spec in METHODS.items() if spec.explores}


def preset(
    method: str,
    l_max: int = DEFAULT_L_MAX,
    budget_s: float = DEFAULT_BUDGET_S,
    physics_free: bool = False,
    *,
    vocabulary: SceneVocabulary,
) -> ExplorerConfig:
    """The configuration of variant `method` in a scene of `vocabulary` (KeyError naming the
    known ones otherwise).

    The deny-listed skills are the scene's (a physics-free scene has no navigation or grasping
    to exclude: its vocabulary lists none); in a world without geometry the radius warm start
    has nothing to work with.
    """
    try:
        spec = PRESETS[method.upper()]
    except KeyError:
        raise KeyError(f"unknown method {method!r}; known: {', '.join(PRESETS)}") from None
    cfg = replace(_preset(spec, vocabulary), budget_s=budget_s).with_lengths(l_max)
    if physics_free:
        cfg = replace(cfg, radii=(1.0,))
    return cfg
