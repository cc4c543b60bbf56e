"""Opening a `kind: pybullet` scene: a SimWorld in an initial-state variant, and the KB."""

from __future__ import annotations

import logging
import time

from domains_store.model import KnowledgeBase
from scenarios.catalog import SceneInfo
from scenarios.rearrangement import load_rearrangement
from workers.sim.world import SimWorld

log = logging.getLogger(__name__)

SETTLE_S = 0.6


def open_pybullet_scene(
    scene: SceneInfo, variant: str | None = None, seed: int = 0, pictures: bool = True
) -> tuple[SimWorld, KnowledgeBase]:
    """Build the scene in a new DIRECT client and let it settle.

    `variant` names one of the scene's initial-state variants (None: the base scene). Physics
    is deterministic, so `seed` changes nothing in the world; it is accepted for the
    protocol. Without `pictures` the robot has no visual meshes (about 100 MB less; the
    physics is the same) and the world cannot render. Returns the world (clock at zero) and
    the robot's initial knowledge."""
    import pybullet
    import pybullet_data

    from scenarios.knowledge import sim_initial_domain, sim_kb
    from workers.sim.builder import build
    from workers.sim.core import SimCore

    spec = load_rearrangement(scene)
    if variant is not None and variant not in spec.variants:
        known = ", ".join(sorted(spec.variants)) or "none"
        raise KeyError(f"scene {scene.name} has no variant {variant!r}; known: {known}")
    t0 = time.perf_counter()
    client = int(pybullet.connect(pybullet.DIRECT))
    try:
        built = build(pybullet, client, spec, variant, pybullet_data.getDataPath(), pictures)
        core = SimCore(pybullet, client, spec, built)
        core.step(round(SETTLE_S / spec.time_step))
        core.sim_time_s = 0.0
        core.steps = 0
        domain = sim_initial_domain(scene, spec.domain)
        world = SimWorld(pybullet, core, domain, pictures=pictures)
        # pybullet's restoreState is deterministic but not bit-identical to the live state it
        # saved; pass the initial state through it once so that a run from a fresh world and a
        # run after restoring any saved state behave exactly alike
        first = world.save()
        world.restore(first)
        world.free(first)
    except Exception:
        pybullet.disconnect(physicsClientId=client)
        raise
    log.debug("scene %s (%s) built in %.3f s", scene.name, variant, time.perf_counter() - t0)
    return world, sim_kb(domain, world.object_types(), scene)
