"""YAML text read with libyaml's parser when PyYAML has it (about 5x faster: a process that
opens a scene reads two files), the pure-Python safe loader otherwise; both are safe loaders."""

from __future__ import annotations

from typing import Any

import yaml

_LOADER: Any = getattr(yaml, "CSafeLoader", yaml.SafeLoader)


def load_yaml(text: str) -> Any:
    """The data of YAML `text`, as `yaml.safe_load` gives it; raises `yaml.YAMLError`."""
    return yaml.load(text, Loader=_LOADER)
