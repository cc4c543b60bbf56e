"""The packages import only downwards (`[tool.importlinter]` in pyproject.toml): the CLI over
the API and the workers, which never import each other, both over the scenes' data, everything
over the store. Imports inside functions count too."""

from __future__ import annotations

from pathlib import Path

from importlinter.cli import lint_imports

PYPROJECT = Path(__file__).resolve().parents[1] / "pyproject.toml"


def test_packages_import_only_downwards() -> None:
    assert lint_imports(config_filename=str(PYPROJECT), no_cache=True, no_logo=True) == 0
