"""Where places into a receptacle land: a scenario's oracle run up to its last navigation and
place, then N positions drawn as exploration draws them around the receptacle (the goal's
first argument), each tried with `nav-in-reach` and `place`; prints how many put the object
inside, outside, or stopped, and the fraction inside.

Usage: python docs/bench/receptacle_places.py --scenario c1 [--n 40] [--seed 0]
"""

from __future__ import annotations

import argparse
import collections
import random

from scenarios.table import get_scenario
from scenarios.vocabulary import DEFAULT_VOCABULARY
from workers.explore.config import ExplorerConfig
from workers.explore.context import ExplorationContext
from workers.explore.sampling import sample_position
from workers.planning.registry import make_planner
from workers.sim.oracle import open_for


def main() -> None:
    ap = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    ap.add_argument("--scenario", required=True)
    ap.add_argument("--n", type=int, default=40)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    scenario = get_scenario(args.scenario)
    goal = scenario.goal_literals()[0]
    receptacle, obj = goal.atom.args
    world, kb = open_for(scenario)
    config = ExplorerConfig(budget_s=10.0, vocabulary=DEFAULT_VOCABULARY)
    ctx = ExplorationContext(
        kb, world, make_planner(), (), random.Random(args.seed), world.save(), config
    )
    plan = scenario.plan()
    for step in plan[:-2]:
        res = world.execute(step[0], list(step[1:]))
        assert res.success, (step, res.reason)
    ready = world.save()
    counts: collections.Counter[str] = collections.Counter()
    for _ in range(args.n):
        world.restore(ready)
        pos = sample_position(ctx.sampler, [receptacle], config.bbox_inflation)
        assert pos is not None
        world.add_position(pos)
        held_from = plan[-2][1]
        res = world.execute("nav-in-reach", [held_from, pos.name, "grasp0", "robot1"])
        if not res.success:
            counts["no pose in reach"] += 1
            continue
        res = world.execute("place", [obj, pos.name, "grasp0", "robot1"])
        if not res.success:
            counts["stopped: " + (res.reason or "")[:40]] += 1
            continue
        counts["inside" if world.holds(goal.atom) else "outside"] += 1
    world.close()
    share = counts["inside"] / args.n
    print(  # noqa: T201
        f"{args.scenario} ({obj} into {receptacle}), {args.n} positions, seed {args.seed}: "
        f"{dict(counts)}; inside {share:.2f}"
    )


if __name__ == "__main__":
    main()
