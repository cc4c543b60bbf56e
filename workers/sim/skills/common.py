"""Guards and helpers the skills share."""

from __future__ import annotations

from workers.sim.core import SimCore
from workers.sim.motion import Guard


def held_bodies(core: SimCore) -> tuple[int, ...]:
    """The body of a held free object (a held part stays part of its furniture)."""
    if core.held is None:
        return ()
    e = core.entity(core.held.entity)
    return () if e.is_part else (e.body,)


def scene_force(core: SimCore) -> float:
    """Normal force (N) of the last step between robot or held object and the rest."""
    held = held_bodies(core)
    own = (*core.robot_bodies, *held)
    total = core.contact_force(core.robot.arm_body, exclude=own)
    for body in held:
        total += core.contact_force(body, exclude=own)
    return total


def collision_guard(limit: float) -> Guard:
    """Stop when the arm or the held object presses on the scene with more than `limit` N."""

    def guard(core: SimCore) -> str | None:
        f = scene_force(core)
        return f"contact force {f:.0f} N above {limit:.0f} N" if f > limit else None

    return guard
