"""Users of the service: roles, token digests and the users file (TOML, `metaskill users`)."""

from __future__ import annotations

import hashlib
import os
import secrets
import tomllib
from dataclasses import dataclass
from enum import IntEnum
from pathlib import Path

from domains_store.names import NAME_PATTERN, is_name


class Role(IntEnum):
    """What a user may do; each includes the ones below it."""

    READ = 1
    WRITE = 2
    ADMIN = 3

    @classmethod
    def parse(cls, text: str) -> Role:
        try:
            return cls[text.strip().upper()]
        except KeyError:
            raise ValueError(f"role {text!r}: one of read, write, admin") from None

    def __str__(self) -> str:
        return self.name.lower()


@dataclass(frozen=True)
class User:
    """A named user: its role and the SHA-256 (hex) of its token."""

    name: str
    role: Role
    token_sha256: str

    @property
    def fingerprint(self) -> str:
        """What a session cookie keeps of the token: enough to notice that it changed."""
        return self.token_sha256[:16]


def token_hash(token: str) -> str:
    return hashlib.sha256(token.encode()).hexdigest()


class UsersFileError(ValueError):
    """The users file cannot be read or says something invalid (the message names where)."""


def load_users_file(path: Path) -> list[User]:
    """The users of a TOML file of `[[users]]` tables with `name`, `role` and `token_sha256`
    (or `token`, the token itself). UsersFileError naming the entry if one is invalid."""
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise UsersFileError(f"{path}: {exc.strerror or exc}") from None
    except tomllib.TOMLDecodeError as exc:
        raise UsersFileError(f"{path}: not TOML ({exc})") from None
    entries = data.get("users", [])
    if not isinstance(entries, list):
        raise UsersFileError(f"{path}: `users` must be an array of tables ([[users]])")
    out = []
    for i, entry in enumerate(entries, 1):
        where = f"{path}: user {i}"
        if not isinstance(entry, dict):
            raise UsersFileError(f"{where}: not a table")
        name = entry.get("name")
        if not isinstance(name, str) or not is_name(name):
            raise UsersFileError(f"{where}: `name` must match {NAME_PATTERN}")
        try:
            role = Role.parse(str(entry.get("role", "")))
        except ValueError as exc:
            raise UsersFileError(f"{where} ({name}): {exc}") from None
        digest = entry.get("token_sha256")
        if digest is None and isinstance(entry.get("token"), str) and entry["token"]:
            digest = token_hash(entry["token"])
        if not isinstance(digest, str) or len(digest) != 64 or not _hex(digest):
            raise UsersFileError(f"{where} ({name}): needs `token_sha256` (64 hex) or `token`")
        out.append(User(name, role, digest.lower()))
    return out


def render_users_file(users: list[User]) -> str:
    """The TOML text of a users file holding `users` (names and digests are checked, so
    nothing in it needs escaping)."""
    out = [
        "# metaskill users: name, role (read, write, admin) and the SHA-256 of the token.",
        "# Made by `metaskill users add`; METASKILL_USERS_FILE names this file.",
    ]
    for u in users:
        if not is_name(u.name) or len(u.token_sha256) != 64 or not _hex(u.token_sha256):
            raise UsersFileError(f"user {u.name!r}: not a name, or not a SHA-256 digest")
        out += ["", "[[users]]", f'name = "{u.name}"', f'role = "{u.role}"']
        out.append(f'token_sha256 = "{u.token_sha256}"')
    return "\n".join(out) + "\n"


def write_users_file(path: Path, users: list[User]) -> None:
    """Replace the users file at `path` with `users` (0600: it says who may do what)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    partial = path.with_name(path.name + ".partial")
    fd = os.open(partial, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    with os.fdopen(fd, "w", encoding="utf-8") as f:
        f.write(render_users_file(users))
    os.replace(partial, path)


def add_user(path: Path, name: str, role: Role) -> str:
    """Add user `name` of `role` to the users file at `path` (made if missing) with a new
    token; the token (only its digest is kept). UsersFileError if the name is taken."""
    users = load_users_file(path) if path.exists() else []
    if not is_name(name):
        raise UsersFileError(f"user name {name!r}: must match {NAME_PATTERN}")
    if any(u.name == name for u in users):
        raise UsersFileError(f"{path}: a user {name!r} exists already (remove it first)")
    token = secrets.token_urlsafe(32)
    write_users_file(path, [*users, User(name, role, token_hash(token))])
    return token


def remove_user(path: Path, name: str) -> None:
    """Remove user `name` from the users file (its sessions end with it)."""
    users = load_users_file(path)
    if not any(u.name == name for u in users):
        raise UsersFileError(f"{path}: no user {name!r}")
    write_users_file(path, [u for u in users if u.name != name])


def _hex(text: str) -> bool:
    try:
        int(text, 16)
    except ValueError:
        return False
    return True
