"""The README stays a short guide for a new user whose commands and links exist."""

from __future__ import annotations

import re
from pathlib import Path

from tests.metaskill.test_cli import _commands

REPO = Path(__file__).resolve().parents[1]
README = REPO / "README.md"


def test_readme_is_short() -> None:
    assert len(README.read_bytes()) < 8 * 1024


def test_readme_names_commands_and_files_that_exist() -> None:
    text = README.read_text()
    known = {" ".join(path) for path, _ in _commands() if path}
    named = set(
        re.findall(r"metaskill ([a-z][a-z\-]*(?: (?:explore|planner|sim|api|lifelong))?)", text)
    )
    assert {"serve", "explore", "execute", "export", "scenes"} <= named
    for words in named:
        assert words in known or words.split()[0] in known, words
    for target in re.findall(r"\]\(([^)#]+)(?:#[^)]*)?\)", text):
        if not target.startswith("http"):
            assert (REPO / target).exists(), target
    for page in ("docs/service.md", "docs/exploration.md", "docs/planning.md", "BENCHMARKS.md"):
        assert page in text
