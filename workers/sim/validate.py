"""Checking a scene bundle before a lab uses it: it loads, settles where it says, every grasp
it declares can be reached, every scenario's oracle reaches its goal, and it has a picture."""

from __future__ import annotations

import logging
import math
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from pydantic import ValidationError

from scenarios.catalog import SceneBundleError, SceneInfo, load_bundle, validation_text
from scenarios.table import ScenarioTable, read_table
from scenarios.yaml_load import load_yaml

log = logging.getLogger(__name__)

#: how far (m) a free object may move while the scene settles and still be where declared:
#: a little sideways, a drop onto its support (a declared height may be a little above it),
#: and a small tilt (a toppled or fallen object is not where it was declared)
REST_HORIZONTAL_M = 0.02
REST_VERTICAL_M = 0.10
REST_TILT_DEG = 15.0


@dataclass(frozen=True)
class Check:
    """One thing checked: what, whether it holds, and why not."""

    what: str
    ok: bool
    message: str = ""


@dataclass
class BundleReport:
    """All checks of a bundle, in the order they ran; `ok` when every one holds."""

    folder: str
    scene: str | None = None
    checks: list[Check] = field(default_factory=list)
    picture: str | None = None
    wall_s: float = 0.0

    @property
    def ok(self) -> bool:
        return bool(self.checks) and all(c.ok for c in self.checks)

    def add(self, what: str, ok: bool, message: str = "") -> bool:
        self.checks.append(Check(what, ok, message))
        return ok

    def to_json(self) -> dict[str, Any]:
        return {
            "folder": self.folder,
            "scene": self.scene,
            "ok": self.ok,
            "checks": [asdict(c) for c in self.checks],
            "picture": self.picture,
            "wall_s": round(self.wall_s, 3),
        }


def validate_bundle(folder: Path, picture: Path | None = None) -> BundleReport:
    """Every check of the bundle in `folder` (a failed load stops the rest; physics checks
    run for simulated scenes only). `picture`: where to write the labelled picture."""
    t0 = time.perf_counter()
    report = BundleReport(str(folder))
    try:
        info = load_bundle(folder)
    except SceneBundleError as exc:
        report.add("scene.yaml", False, str(exc))
        return _done(report, t0)
    report.scene = info.name
    report.add("scene.yaml", True, f"{info.kind} scene {info.name}")
    table: ScenarioTable | None = None
    if info.table_file is not None:
        try:
            table = read_table(info.table_file, info.name)
        except SceneBundleError as exc:
            report.add("scenarios.yaml", False, str(exc))
            return _done(report, t0)
        report.add("scenarios.yaml", True, f"{len(table.scenarios)} scenarios")
    if not _knowledge(report, info):
        return _done(report, t0)
    if info.simulated:
        _physics(report, info, table, picture)
    elif table is not None:
        report.add("oracles", True, "a physics-free scene's oracles run in `metaskill simulate`")
    return _done(report, t0)


def _done(report: BundleReport, t0: float) -> BundleReport:
    report.wall_s = time.perf_counter() - t0
    return report


def _knowledge(report: BundleReport, info: SceneInfo) -> bool:
    """The robot's initial knowledge of the scene can be read (its domain parses and types
    every object)."""
    from domains_store.pddl_parse import PDDLError
    from scenarios.knowledge import SceneDataError, scene_initial_kb

    try:
        kb = scene_initial_kb(info)
    except ValidationError as exc:
        return report.add("spec", False, _spec_error(info, exc))
    except SceneDataError as exc:
        cause = exc.__cause__
        if isinstance(cause, ValidationError):
            return report.add("spec", False, _spec_error(info, cause))
        return report.add("knowledge", False, str(exc))
    except (PDDLError, ValueError, KeyError, OSError) as exc:
        return report.add("knowledge", False, f"{type(exc).__name__}: {exc}")
    objects = len(dict(kb.all_objects()))
    skills = len(kb.domain.actions)
    if info.simulated:
        from workers.sim.skills.registry import skill_names

        unknown = sorted(a.name for a in kb.domain.actions if a.name not in skill_names())
        if unknown:
            return report.add(
                "knowledge",
                False,
                f"actions with no skill of that name: {', '.join(unknown)} "
                f"(the skills: {', '.join(skill_names())})",
            )
    return report.add("knowledge", True, f"{objects} objects, {skills} skills")


def _spec_error(info: SceneInfo, exc: ValidationError) -> str:

    spec = info.folder / "scene.yaml"
    return f"{spec}: {validation_text(exc, load_yaml(spec.read_text(encoding='utf-8')))}"


def _physics(
    report: BundleReport, info: SceneInfo, table: ScenarioTable | None, picture: Path | None
) -> None:
    from workers.sim.scene import open_pybullet_scene
    from workers.sim.skills.navigate import navigate

    try:
        world, _kb = open_pybullet_scene(info, None, 0)
    except Exception as exc:  # a URDF that does not load, a bad mesh: the reason, not a crash
        report.add("load", False, f"{type(exc).__name__}: {exc}")
        return
    try:
        core = world.core
        report.add("load", True, f"{len(core.entities)} entities settled")
        spec = core.scene
        for obj in spec.objects:
            if obj.fixed:
                continue
            e = core.entity(obj.name)
            at, orn = core.pose(e)
            dx = math.hypot(at[0] - obj.pose.xyz[0], at[1] - obj.pose.xyz[1])
            dz = abs(at[2] - obj.pose.xyz[2])
            tilt = _tilt_deg(orn, obj.pose.rpy)
            ok = dx <= REST_HORIZONTAL_M and dz <= REST_VERTICAL_M and tilt <= REST_TILT_DEG
            report.add(
                f"rests: {obj.name}",
                ok,
                f"moved {dx * 100:.1f} cm sideways, {dz * 100:.1f} cm up or down and tilted "
                f"{tilt:.0f} degrees while settling",
            )
        start = world.save()
        for name, e in core.entities.items():
            for i, _grasp in enumerate(e.grasps):
                gid = f"grasp{i}"
                world.restore(start)
                result = navigate(core, name, gid, reach=True)
                report.add(
                    f"reachable: {name} {gid}",
                    result.success,
                    "" if result.success else f"from no base pose: {result.reason}",
                )
        world.restore(start)
        if picture is not None:
            from workers.snapshots import render

            picture.parent.mkdir(parents=True, exist_ok=True)
            render(world, picture)
            report.picture = str(picture)
    finally:
        world.close()
    for sc in table.scenarios if table is not None else ():
        report.add(f"oracle: {sc.id}", *_oracle(info, sc))


def _oracle(info: SceneInfo, sc: Any) -> tuple[bool, str]:
    """Whether scenario `sc`'s oracle reaches its goal in a fresh world of `info`."""
    from workers.sim.oracle import run_plan
    from workers.sim.scene import open_pybullet_scene

    try:
        world, kb = open_pybullet_scene(info, sc.variant, 0)
    except Exception as exc:
        return False, f"{type(exc).__name__}: {exc}"
    try:
        for p in sc.position_objects():
            kb = kb.with_position(p)
            world.add_position(p)
        conts = [dict(s.continuous) if s.continuous else None for s in sc.oracle]
        report, summary = run_plan(world, kb, sc.plan(), sc.goal_literals(), conts)
    except Exception as exc:  # an oracle naming what the scene lacks
        return False, f"{type(exc).__name__}: {exc}"
    finally:
        world.close()
    if report.failed is not None:
        f = report.failed
        return False, f"step {f.index + 1} ({' '.join(f.step)}) failed: {f.reason}"
    if not report.goal_reached:
        return False, "every step ran, but the goal does not hold"
    return True, f"{len(sc.oracle)} steps, simulated {summary['sim_time_s']} s"


def _tilt_deg(orn: tuple[float, ...], rpy_deg: tuple[float, float, float]) -> float:
    """The angle (degrees) between the body's up axis now and as declared."""
    from workers.sim.geometry import quat_rpy, rotate

    declared = quat_rpy(*(math.radians(a) for a in rpy_deg))
    now_up = rotate(tuple(orn), (0.0, 0.0, 1.0))  # type: ignore[arg-type]
    then_up = rotate(declared, (0.0, 0.0, 1.0))
    dot = sum(a * b for a, b in zip(now_up, then_up, strict=True))
    return math.degrees(math.acos(max(-1.0, min(1.0, dot))))
