"""Where places into an open drawer land: drawer1 opened 0.28 m, the cube in hand, then N
positions drawn as exploration draws them around drawer1, each tried with `nav-in-reach` and
`place`; prints how many put the cube inside, outside, or stopped.

Usage: python docs/bench/drawer_places.py [--region bin|box] [--n 40] [--seed 0]
`bin` (the default) draws as exploration does now (`sampling.sample_position`: an open drawer's
open bin); `box` draws in drawer1's bounding box inflated by 0.1 m, as before c0ac04d.
"""

from __future__ import annotations

import argparse
import collections
import random

from domains_store.model import Atom, Position
from scenarios.vocabulary import DEFAULT_VOCABULARY
from workers.explore.config import ExplorerConfig
from workers.explore.context import ExplorationContext
from workers.explore.sampling import _in_box, sample_position
from workers.planning.registry import make_planner
from workers.sim.world import SimWorld
from workers.worlds import open_scene

INFLATION = 0.1
OPEN_BY = 0.28


def _draw(ctx: ExplorationContext, world: SimWorld, region: str) -> Position:
    if region == "bin":
        pos = sample_position(ctx.sampler, ["drawer1"], INFLATION)
        assert pos is not None
        return pos
    (x0, y0, z0), (x1, y1, z1) = world.bounding_box("drawer1")
    i = INFLATION
    box = ((x0 - i, y0 - i, z0 - i), (x1 + i, y1 + i, z1 + i))
    ctx.rng.choice(["drawer1"])  # the entity, drawn as `sample_position` draws it
    u = (ctx.rng.random(), ctx.rng.random(), ctx.rng.random())
    return ctx.positions.new(_in_box(world, box, u), None)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--region", choices=("bin", "box"), default="bin")
    ap.add_argument("--n", type=int, default=40)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    world, kb = open_scene("rearrangement")
    assert isinstance(world, SimWorld)
    start = world.save()
    config = ExplorerConfig(budget_s=10.0, vocabulary=DEFAULT_VOCABULARY)
    rng = random.Random(args.seed)
    ctx = ExplorationContext(kb, world, make_planner(), (), rng, start, config)
    opening = [
        ("nav-in-reach", ["origin", "drawer1", "grasp0", "robot1"], None),
        ("grasp-part", ["drawer1", "grasp0", "robot1"], None),
        (
            "move",
            ["drawer1", "grasp0", "robot1"],
            {"?direction": (0.0, -1.0, 0.0), "?distance": OPEN_BY},
        ),
        ("nav-in-reach", ["drawer1", "cube1", "grasp0", "robot1"], None),
        ("grasp", ["cube1", "grasp0", "robot1"], None),
    ]
    for skill, skill_args, continuous in opening:
        res = world.execute(skill, skill_args, continuous)
        assert res.success, (skill, res.reason)
    ready = world.save()
    counts: collections.Counter[str] = collections.Counter()
    for _ in range(args.n):
        world.restore(ready)
        pos = _draw(ctx, world, args.region)
        world.add_position(pos)
        res = world.execute("nav-in-reach", ["cube1", pos.name, "grasp0", "robot1"])
        if not res.success:
            counts["no pose in reach"] += 1
            continue
        res = world.execute("place", ["cube1", pos.name, "grasp0", "robot1"])
        if not res.success:
            counts["stopped by a contact"] += 1
            continue
        counts["inside" if world.holds(Atom("inside", ("drawer1", "cube1"))) else "outside"] += 1
    world.close()
    print(f"{args.region}, {args.n} positions, seed {args.seed}: {dict(counts)}")  # noqa: T201


if __name__ == "__main__":
    main()
