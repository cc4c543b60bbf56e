"""Arm motion primitives that advance the simulation: joint moves, gripper, waiting.

Every primitive steps physics through `SimCore.step` and may stop early when a guard (a
function of the world checked after every step) returns a reason.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

from workers.sim.robot import FINGER_OPEN

if TYPE_CHECKING:
    from workers.sim.core import SimCore

#: A guard returns a reason to stop, or None to go on.
Guard = Callable[["SimCore"], str | None]

SETTLE_TOL = 0.01  # rad
OPEN_FORCE_FACTOR = 2.5
MAX_SETTLE_S = 0.15


@dataclass(frozen=True)
class Motion:
    """The outcome of a motion: `stopped` is the guard's reason when it stopped early."""

    done: bool
    stopped: str | None = None


def move_joints(
    core: SimCore,
    target: tuple[float, ...],
    speed: float,
    guard: Guard | None = None,
    min_time: float = 0.06,
) -> Motion:
    """Move the arm to `target` along a straight line in joint space, the fastest joint at
    `speed` rad/s, taking at least `min_time` seconds.

    Before: any arm state. After: the arm is at `target` (within SETTLE_TOL) or stopped where
    the guard fired; the motors then hold the reached joints."""
    start = core.robot.arm_joints()
    span = max(abs(t - s) for t, s in zip(target, start, strict=True))
    steps = max(math.ceil(span / speed / core.dt), math.ceil(min_time / core.dt), 1)
    for i in range(1, steps + 1):
        f = i / steps
        core.robot.command_arm(tuple(s + f * (t - s) for s, t in zip(start, target, strict=True)))
        core.step()
        if guard is not None and (why := guard(core)) is not None:
            core.robot.command_arm(core.robot.arm_joints())
            return Motion(False, why)
    for _ in range(int(MAX_SETTLE_S / core.dt)):
        now = core.robot.arm_joints()
        if max(abs(t - n) for t, n in zip(target, now, strict=True)) < SETTLE_TOL:
            break
        core.step()
        if guard is not None and (why := guard(core)) is not None:
            core.robot.command_arm(core.robot.arm_joints())
            return Motion(False, why)
    return Motion(True)


def set_gripper(core: SimCore, opening: float, force: float, seconds: float) -> None:
    """Command both fingers to `opening` (m each) and let `seconds` pass."""
    core.robot.command_fingers(opening, force)
    wait(core, seconds)


def open_gripper(core: SimCore, seconds: float = 0.25) -> None:
    """Open the fingers (with more force than they close) until both are nearly open or
    `seconds` passed, so that a released object is not dragged along."""
    core.robot.command_fingers(FINGER_OPEN, OPEN_FORCE_FACTOR * core.scene.skills.finger_force)
    for _ in range(round(seconds / core.dt)):
        if min(core.robot.fingers()) >= 0.9 * FINGER_OPEN:
            break
        core.step()


def wait(core: SimCore, seconds: float, guard: Guard | None = None) -> Motion:
    """Step for `seconds` with the current motor targets."""
    for _ in range(round(seconds / core.dt)):
        core.step()
        if guard is not None and (why := guard(core)) is not None:
            return Motion(False, why)
    return Motion(True)
