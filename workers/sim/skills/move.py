"""The move skill: a force-bounded straight motion of the held part or object, then release."""

from __future__ import annotations

import math
from collections.abc import Sequence

from workers.sim.core import SimCore
from workers.sim.geometry import Vec3, add
from workers.sim.motion import move_joints, wait
from workers.sim.skills.common import SkillCall, check_grasp_id, release_and_back_off
from workers.world import ContinuousParam, ExecResult

WAYPOINT = 0.03  # m between IK waypoints
LAG_LIMIT = 0.05  # m the TCP may fall behind the commanded motion before it counts as blocked

MOVE_DIRECTIONS: tuple[tuple[float, ...], ...] = (
    (1.0, 0.0, 0.0),
    (-1.0, 0.0, 0.0),
    (0.0, 1.0, 0.0),
    (0.0, -1.0, 0.0),
    (0.0, 0.0, 1.0),
    (0.0, 0.0, -1.0),
)
#: move's parameters the planner never sees: a unit direction and a distance (m)
MOVE_PARAMS = (
    ContinuousParam("?direction", "vector", choices=MOVE_DIRECTIONS, default=(0.0, -1.0, 0.0)),
    ContinuousParam("?distance", "scalar", low=0.05, high=0.35, default=0.25),
)


def move_skill(call: SkillCall) -> ExecResult:
    """`move ?obj ?gid ?rob` with `?direction` and `?distance` (MOVE_PARAMS' defaults if not
    given): move the held part or object `?obj` along the direction, then let go."""
    obj = call.args[0]
    check_grasp_id(call.args[1])
    direction = call.continuous.get("?direction", MOVE_PARAMS[0].default)
    distance = call.continuous.get("?distance", MOVE_PARAMS[1].default)
    if not isinstance(direction, tuple | list) or not isinstance(distance, int | float):
        return ExecResult(False, "move needs a 3-vector ?direction and a number ?distance")
    return move(call.core, obj, [float(v) for v in direction], float(distance))


def move(core: SimCore, obj: str, direction: Sequence[float], distance: float) -> ExecResult:
    """Move the held `obj` by `distance` metres along `direction`, then let go.

    Before: `obj` in the hand. After success: the TCP moved along the line until the distance
    was covered or the grasp constraint's force exceeded `move_force` (a drawer at its end
    stop, a blocked object); the hand released and backed off along its approach axis. The
    result tells how far it got. On failure (not holding `obj`, a bad direction, a path out
    of reach) nothing moved."""
    t0 = core.sim_time_s
    if core.held is None or core.held.entity != obj:
        what = "nothing" if core.held is None else core.held.entity
        return ExecResult(False, f"not holding {obj} (holding {what})")
    norm = math.sqrt(sum(float(c) ** 2 for c in direction))
    if len(direction) != 3 or norm < 1e-9:
        return ExecResult(False, f"bad direction {list(direction)}")
    if not 0.0 < distance <= 1.0:
        return ExecResult(False, f"distance {distance} outside (0, 1] m")
    d: Vec3 = (direction[0] / norm, direction[1] / norm, direction[2] / norm)
    start, orn = core.robot.tcp_pose()
    n = max(1, math.ceil(distance / WAYPOINT))
    path: list[tuple[float, ...]] = []
    q = core.robot.arm_joints()
    for i in range(1, n + 1):
        sol = core.robot.follow(add(start, d, distance * i / n), orn, q)
        if sol is None:
            return ExecResult(
                False,
                f"motion of {obj} leaves the arm's reach after {distance * (i - 1) / n:.2f} m",
            )
        path.append(sol)
        q = sol
    sk = core.scene.skills
    limit = sk.move_force
    commanded = [0.0]

    def guard(c: SimCore) -> str | None:
        f = c.constraint_vector()
        along = abs(f[0] * d[0] + f[1] * d[1] + f[2] * d[2])
        if along > limit:
            return f"force {along:.0f} N along the motion above {limit:.0f} N"
        p = c.robot.tcp_pose()[0]
        progress = sum((p[k] - start[k]) * d[k] for k in range(3))
        if commanded[0] - progress > LAG_LIMIT:
            return f"blocked after {progress:.3f} m"
        return None

    stopped = None
    for i, q in enumerate(path, 1):
        commanded[0] = distance * (i - 1) / n
        m = move_joints(core, q, sk.joint_speed, guard, distance / n / sk.cartesian_speed)
        if not m.done:
            stopped = m.stopped
            break
    moved = math.dist(start, core.robot.tcp_pose()[0])
    release_and_back_off(core)
    wait(core, 0.05)
    note = f"moved {moved:.3f} m" + (f", stopped: {stopped}" if stopped else "")
    return ExecResult(True, note, sim_time_s=core.sim_time_s - t0)
