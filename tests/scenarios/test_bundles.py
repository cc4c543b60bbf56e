"""Scene bundles of one's own: loaded from METASKILL_SCENES (and `--scenes`), with their own
scenario tables; every mistake is refused naming its file and field; the tools `scene new`,
`scene validate`, `oracle --scene` and `execute --scene`."""

from __future__ import annotations

import json
import shutil
from collections.abc import Iterator
from pathlib import Path

import pytest
from typer.testing import CliRunner

from metaskill.cli import app as cli
from scenarios.catalog import (
    SCENES_DIR,
    SCENES_ENV,
    SceneBundleError,
    get_scene,
    list_scenes,
    load_bundle,
    use_scene_dirs,
)
from scenarios.table import get_scenario, list_scenarios

runner = CliRunner()


@pytest.fixture
def scenes_env(monkeypatch: pytest.MonkeyPatch) -> Iterator[pytest.MonkeyPatch]:
    """METASKILL_SCENES may be set by the test; the catalog is read again before and after."""
    # set (to nothing) through monkeypatch, so that whatever the test or the CLI (`--scenes`
    # writes os.environ) leaves there is undone
    monkeypatch.setenv(SCENES_ENV, "")
    use_scene_dirs([])
    yield monkeypatch
    monkeypatch.setenv(SCENES_ENV, "")
    use_scene_dirs([])


@pytest.fixture
def labroom(tmp_path: Path) -> Path:
    """A bundle made by `metaskill scene new labroom --table` (a folder of bundles)."""
    result = runner.invoke(cli, ["scene", "new", "labroom", str(tmp_path / "scenes"), "--table"])
    assert result.exit_code == 0, result.output
    return tmp_path / "scenes"


def _copy(src: Path, dst: Path, name: str, edit: tuple[str, str] | None = None) -> Path:
    """A copy of bundle `src` named `name`, without a table, with one text replacement."""
    shutil.copytree(src, dst / name)
    (dst / name / "scenarios.yaml").unlink(missing_ok=True)
    spec = dst / name / "scene.yaml"
    text = spec.read_text().replace("name: labroom", f"name: {name}", 1)
    if edit is not None:
        assert edit[0] in text, edit
        text = text.replace(*edit)
    spec.write_text(text)
    return dst / name


def test_a_bundle_in_metaskill_scenes_is_a_scene_with_its_own_table(
    scenes_env: pytest.MonkeyPatch, labroom: Path
) -> None:
    scenes_env.setenv(SCENES_ENV, str(labroom))
    use_scene_dirs([])
    assert {"labroom", "rearrangement", "pantry"} <= {s.name for s in list_scenes()}
    info = get_scene("labroom")
    assert info.folder == labroom / "labroom" and info.kind == "pybullet"
    rows = list_scenarios("labroom")
    assert [r.id for r in rows][:2] == ["labrooma", "labroomb"]
    assert get_scenario("labroomc1").scene == "labroom"
    assert get_scenario("c1").scene == "rearrangement"  # the package's table is still there
    # the CLI lists it, with the scene of each scenario
    out = runner.invoke(cli, ["scenes", "--json"])
    data = json.loads(out.output)
    assert {"id": "labroomc1", "scene": "labroom"}.items() <= next(
        r for r in data["scenarios"] if r["id"] == "labroomc1"
    ).items()


def test_scenes_on_the_command_line_are_loaded_too(
    scenes_env: pytest.MonkeyPatch, labroom: Path
) -> None:
    out = runner.invoke(cli, ["--scenes", str(labroom / "labroom"), "scenes"])
    assert out.exit_code == 0, out.output
    assert "labroomc1" in out.output and "labroom" in out.output


def test_bad_bundles_are_refused_naming_file_and_field(
    scenes_env: pytest.MonkeyPatch, labroom: Path, tmp_path: Path
) -> None:
    src, bad = labroom / "labroom", tmp_path / "bad"
    cases = {
        "missing": (("gravity: -9.81", ""), "gravity: Field required"),
        "escape": (("urdf: lego/lego.urdf", "urdf: ../../lego.urdf"), "objects[lego].urdf"),
        "outside": (("domain: domain.pddl", "domain: ../labroom/domain.pddl"), "leaves the bundle"),
        "absolute": (("domain: domain.pddl", "domain: /etc/passwd"), "relative to the bundle"),
        "nofile": (("domain: domain.pddl", "domain: other.pddl"), "no file 'other.pddl'"),
    }
    for name, (edit, expected) in cases.items():
        folder = _copy(src, bad, name, edit)
        if name in ("missing", "escape"):
            # the spec of the simulated scene is checked where it is read, field by field
            result = runner.invoke(cli, ["scene", "validate", str(folder), "--json"])
            assert result.exit_code == 1, (name, result.output)
            report = json.loads(result.output)
            failed = [c for c in report["checks"] if not c["ok"]]
            assert failed and expected in failed[0]["message"], (name, failed)
            assert str(folder / "scene.yaml") in failed[0]["message"]
        else:
            with pytest.raises(SceneBundleError, match=expected):
                load_bundle(folder)
    # a folder whose name is not its scene's
    renamed = _copy(src, bad, "wrongname")
    (renamed / "scene.yaml").write_text(
        (renamed / "scene.yaml").read_text().replace("name: wrongname", "name: other")
    )
    with pytest.raises(SceneBundleError, match="differs from its folder"):
        load_bundle(renamed)
    # a second scene of a name already taken, and scenario ids used twice across scenes
    twin = tmp_path / "twin"
    shutil.copytree(SCENES_DIR / "rearrangement", twin / "rearrangement")
    scenes_env.setenv(SCENES_ENV, str(twin))
    use_scene_dirs([])
    with pytest.raises(SceneBundleError, match="also in"):
        list_scenes()
    dup = tmp_path / "dup"
    _copy(src, dup, "dupscene")
    shutil.copy(SCENES_DIR / "rearrangement" / "scenarios.yaml", dup / "dupscene")
    text = (
        (dup / "dupscene" / "scenarios.yaml")
        .read_text()
        .replace("scene: rearrangement", "scene: dupscene")
    )
    (dup / "dupscene" / "scenarios.yaml").write_text(text)
    scenes_env.setenv(SCENES_ENV, str(dup))
    use_scene_dirs([])
    with pytest.raises(SceneBundleError, match="ids must be unique"):
        list_scenarios()
    # the CLI says so and stops
    out = runner.invoke(cli, ["--scenes", str(twin), "scenes"])
    assert out.exit_code == 2 and "also in" in out.output


def test_scene_validate_checks_a_bundle_in_pybullet(
    scenes_env: pytest.MonkeyPatch, tmp_path: Path, labroom: Path
) -> None:
    picture = tmp_path / "pic.png"
    result = runner.invoke(
        cli, ["scene", "validate", str(labroom / "labroom"), "--picture", str(picture), "--json"]
    )
    assert result.exit_code == 0, result.output
    report = json.loads(result.output)
    names = [c["what"] for c in report["checks"]]
    assert report["ok"] and report["scene"] == "labroom"
    assert "rests: cube1" in names and "reachable: drawer1 grasp0" in names
    assert "oracle: labroomc1" in names and "oracle: labroome" in names
    assert picture.stat().st_size > 10_000 and picture.with_suffix(".json").is_file()


def test_a_bundle_whose_object_falls_or_whose_oracle_fails_is_not_valid(
    scenes_env: pytest.MonkeyPatch, tmp_path: Path, labroom: Path
) -> None:
    src = labroom / "labroom"
    spec = (src / "scene.yaml").read_text()
    # the cube declared beside the table: it falls to the floor
    cube = spec.index("name: cube1")
    pose = spec.index("xyz:", cube)
    end = spec.index("]", pose)
    broken = spec[:pose] + "xyz: [1.9, 1.9, 0.9" + spec[end:]
    (src / "scene.yaml").write_text(broken)
    result = runner.invoke(cli, ["scene", "validate", str(src), "--json"])
    assert result.exit_code == 1
    failed = {c["what"]: c["message"] for c in json.loads(result.output)["checks"] if not c["ok"]}
    assert "rests: cube1" in failed and "up or down" in failed["rests: cube1"]
    # an oracle that does not reach its goal
    (src / "scene.yaml").write_text(spec)
    table = (src / "scenarios.yaml").read_text()
    (src / "scenarios.yaml").write_text(table.replace("(on cupboard cube1)", "(on shelf cube1)", 1))
    result = runner.invoke(cli, ["scene", "validate", str(src), "--json"])
    assert result.exit_code == 1
    failed = {c["what"]: c["message"] for c in json.loads(result.output)["checks"] if not c["ok"]}
    assert list(failed) == ["oracle: labrooma"], failed
    assert "goal does not hold" in failed["oracle: labrooma"]


def test_oracle_and_execute_take_a_scene(
    scenes_env: pytest.MonkeyPatch, labroom: Path, tmp_path: Path
) -> None:
    scenes_env.setenv(SCENES_ENV, str(labroom))
    use_scene_dirs([])
    out = runner.invoke(cli, ["oracle", "--scene", "labroom", "--json"])
    assert out.exit_code == 0, out.output
    oracles = json.loads(out.output)["oracles"]
    assert len(oracles) == 9 and all(o["success"] for o in oracles)
    assert runner.invoke(cli, ["oracle", "--scene", "pantry"]).exit_code == 2  # no table
    assert runner.invoke(cli, ["oracle"]).exit_code == 2
    # a plan in a scene, with a goal given: (a)'s oracle
    sc = get_scenario("labrooma")
    positions = tmp_path / "a.json"
    steps = [list(s.step) for s in sc.oracle]
    positions.write_text(json.dumps({"steps": steps, "positions": dict(sc.positions)}))
    args = ["execute", "--scene", "labroom", "--plan", str(positions), "--json"]
    good = runner.invoke(cli, [*args, "--goal", sc.goal])
    assert good.exit_code == 0, good.output
    assert json.loads(good.output)["goal_reached"] is True
    wrong = runner.invoke(cli, [*args, "--goal", "(on cupboard duck)"])
    assert wrong.exit_code == 1 and json.loads(wrong.output)["success"] is False
    assert runner.invoke(cli, [*args]).exit_code == 2  # a scene has no goal of its own


def test_a_bundle_whose_domain_names_no_skill_is_not_valid(
    scenes_env: pytest.MonkeyPatch, labroom: Path
) -> None:
    src = labroom / "labroom"
    domain = (src / "domain.pddl").read_text()
    assert "(:action grasp-part" in domain, "a new bundle grasps parts with their own action"
    (src / "domain.pddl").write_text(domain.replace("(:action grasp-part", "(:action grab-part"))
    result = runner.invoke(cli, ["scene", "validate", str(src), "--json"])
    assert result.exit_code == 1
    failed = {c["what"]: c["message"] for c in json.loads(result.output)["checks"] if not c["ok"]}
    assert "grab-part" in failed["knowledge"] and "grasp-part" in failed["knowledge"]
