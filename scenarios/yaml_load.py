"""YAML text read with libyaml's parser when PyYAML has it (about 5x faster: a process that
opens a scene reads two files), the pure-Python safe loader otherwise; both are safe loaders."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import yaml

_LOADER: Any = getattr(yaml, "CSafeLoader", yaml.SafeLoader)


def load_yaml(text: str) -> Any:
    """The data of YAML `text`, as `yaml.safe_load` gives it; raises `yaml.YAMLError`."""
    return yaml.load(text, Loader=_LOADER)


def read_yaml_file(path: Path, error: Callable[[str], Exception]) -> Any:
    """The data of the YAML file at `path` (`{}` for an empty one); `error(message)` is
    raised, the message naming the file, where it cannot be read or is not YAML."""
    try:
        return load_yaml(path.read_text(encoding="utf-8")) or {}
    except OSError as exc:
        raise error(f"{path}: {exc.strerror or exc}") from None
    except yaml.YAMLError as exc:
        raise error(f"{path}: not YAML: {exc}") from None
