"""Whether the robot can put cube1 inside the shelf: cube1 grasped and placed at 45 positions
over the shelf's five slots (three depths, three places across); one line per position with
where it ended and why the place failed, if it did.

Usage: python docs/bench/shelf_probe.py
"""

from __future__ import annotations

import sys

from domains_store.model import Position, pos
from workers.execution import execute_step, goal_holds
from workers.worlds import open_scene

#: heights just above the boards' tops (0.03 + k * 0.274 m) and the shelf's depth and width
HEIGHTS = (0.06, 0.33, 0.61, 0.88, 1.16)
DEPTHS = (-1.42, -1.5, -1.58)
ACROSS = (-0.3, 0.0, 0.3)


def main() -> int:
    world, kb = open_scene("rearrangement")
    start = world.save()
    goal = (pos("inside", "shelf", "cube1"),)
    kb = kb.with_object_types("pos-9-9", ["position"])
    inside = 0
    for z in HEIGHTS:
        for x in ACROSS:
            for y in DEPTHS:
                world.restore(start)
                k = kb.with_position(Position("pos-9-9", (x, y, z)))
                steps = [
                    ("nav-in-reach", "origin", "cube1", "grasp0", "robot1"),
                    ("grasp", "cube1", "grasp0", "robot1"),
                    ("nav-in-reach", "cube1", "pos-9-9", "grasp0", "robot1"),
                    ("place", "cube1", "pos-9-9", "grasp0", "robot1"),
                ]
                why = ""
                for i, step in enumerate(steps):
                    rep = execute_step(world, k, step, index=i)
                    if not rep.success:
                        why = f"{step[0]} failed: {rep.reason}"
                        break
                held = goal_holds(world, goal)
                inside += held
                lo, _ = world.core.aabb(world.core.entity("cube1"))  # type: ignore[attr-defined]
                sys.stdout.write(
                    f"({x:+.2f}, {y:.2f}, {z:.2f}): {'inside' if held else 'not inside'}, "
                    f"cube bottom at z={lo[2]:.2f}; {why or 'every step ran'}\n"
                )
    world.close()
    sys.stdout.write(f"inside the shelf: {inside} of 45\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
