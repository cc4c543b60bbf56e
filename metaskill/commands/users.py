"""`metaskill users`: the named users of a service, their roles and tokens (a TOML file)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from metaskill.cli_common import fail, say

app = typer.Typer(
    help="Named users with roles (read, write, admin) for the service and its web UI.",
    no_args_is_help=True,
)

FileOption = Annotated[
    Path,
    typer.Option(
        "--file",
        help="The users file (the service reads the one METASKILL_USERS_FILE names).",
        envvar="METASKILL_USERS_FILE",
    ),
]


@app.command("add")
def add_cmd(
    name: Annotated[str, typer.Argument(help="The user's name (letters, digits, - and _).")],
    role: Annotated[str, typer.Option(help="read, write or admin.")] = "write",
    file: FileOption = Path("data/users.toml"),
) -> None:
    """Add a user with a new token, printed once: only its SHA-256 is kept in the file."""
    from domains_store.users import Role, UsersFileError, add_user

    try:
        token = add_user(file, name, Role.parse(role))
    except (UsersFileError, ValueError) as exc:
        fail(str(exc))
    say(f"user {name} ({role}) added to {file}; the token (shown only now):")
    say(token)
    say(f"the service reads the file with METASKILL_USERS_FILE={file}")


@app.command("list")
def list_cmd(file: FileOption = Path("data/users.toml")) -> None:
    """The users of the file and their roles (never their tokens)."""
    from domains_store.users import UsersFileError, load_users_file

    try:
        users = load_users_file(file)
    except UsersFileError as exc:
        fail(str(exc))
    for u in users:
        say(f"{u.name:24s} {u.role}")


@app.command("remove")
def remove_cmd(
    name: Annotated[str, typer.Argument(help="The user to remove.")],
    file: FileOption = Path("data/users.toml"),
) -> None:
    """Remove a user: their token and sessions stop working once the service restarts."""
    from domains_store.users import UsersFileError, remove_user

    try:
        remove_user(file, name)
    except UsersFileError as exc:
        fail(str(exc))
    say(f"user {name} removed from {file}")
