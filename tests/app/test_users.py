"""Named users with roles, the UI's sign-in (signed HttpOnly SameSite=Strict cookie, CSRF on
every write made with it), who did what on jobs, versions and aliases, the OpenAPI security
as enforced, and archiving and renaming domains (admin)."""

from __future__ import annotations

import uuid
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from fastapi.testclient import TestClient
from pydantic import SecretStr
from typer.testing import CliRunner

from app.auth import SESSION_COOKIE, Directory, safe_next
from app.main import create_app
from domains_store.settings import Settings
from domains_store.users import (
    Role,
    User,
    UsersFileError,
    add_user,
    load_users_file,
    token_hash,
)
from metaskill.cli import app as cli
from tests.app.conftest import new_domain, unique

GOAL = {"scene": "pantry", "goal": "(holding cube1)", "budget_s": 5}


@pytest.fixture(scope="module")
def people(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict[str, str]]:
    """A users file with an admin, a writer and a reader, and their tokens."""
    path = tmp_path_factory.mktemp("users") / "users.toml"
    tokens = {
        "ada": add_user(path, "ada", Role.ADMIN),
        "writer": add_user(path, "writer1", Role.WRITE),
        "reader": add_user(path, "reader1", Role.READ),
    }
    return path, tokens


@pytest.fixture
def app_of(settings: Settings, people: tuple[Path, dict[str, str]]) -> Iterator[Any]:
    """A client of a new app over the users file (a queue of its own)."""
    made: list[TestClient] = []

    def make(**update: Any) -> TestClient:
        mine = settings.model_copy(
            update={
                "redis_prefix": f"u-{uuid.uuid4().hex[:8]}",
                "users_file": people[0],
                **update,
            }
        )
        client = TestClient(create_app(mine, reconciler=False))
        client.__enter__()
        made.append(client)
        return client

    yield make
    for c in made:
        c.__exit__(None, None, None)


@pytest.fixture
def users(app_of: Any) -> TestClient:
    return app_of()  # type: ignore[no-any-return]


def bearer(token: str) -> dict[str, str]:
    return {"Authorization": f"Bearer {token}"}


def sign_in(client: TestClient, token: str) -> str:
    """Sign in through the form; the session's CSRF token (from a page's meta tag)."""
    r = client.post("/ui/login", data={"token": token, "next": "/ui/jobs"}, follow_redirects=False)
    assert r.status_code == 303 and r.headers["location"] == "/ui/jobs", r.text
    page = client.get("/ui/").text
    marker = '<meta name="csrf-token" content="'
    assert marker in page
    return page.split(marker, 1)[1].split('"', 1)[0]


# --- the users file ------------------------------------------------------------------------


def test_a_users_file_names_users_and_refuses_what_is_wrong(tmp_path: Path) -> None:
    path = tmp_path / "u.toml"
    token = add_user(path, "ada", Role.ADMIN)
    assert path.stat().st_mode & 0o777 == 0o600
    assert token not in path.read_text() and token_hash(token) in path.read_text()
    assert load_users_file(path) == [User("ada", Role.ADMIN, token_hash(token))]
    with pytest.raises(UsersFileError, match="exists already"):
        add_user(path, "ada", Role.READ)
    for text, message in (
        ('[[users]]\nname = "Bad Name"\nrole = "read"\ntoken = "x"\n', "`name` must match"),
        ('[[users]]\nname = "bob"\nrole = "boss"\ntoken = "x"\n', "one of read, write, admin"),
        ('[[users]]\nname = "bob"\nrole = "read"\n', "needs `token_sha256`"),
        ("users = 3\n", "array of tables"),
        ("[[users]\n", "not TOML"),
    ):
        path.write_text(text)
        with pytest.raises(UsersFileError, match=message):
            load_users_file(path)
    with pytest.raises(UsersFileError, match="another user's token"):
        Directory(
            [User("a", Role.READ, "0" * 64), User("b", Role.ADMIN, "0" * 64)], reads_closed=True
        )


def test_the_users_command_adds_lists_and_removes(tmp_path: Path) -> None:
    path = tmp_path / "users.toml"
    added = CliRunner().invoke(
        cli, ["users", "add", "grace", "--role", "read", "--file", str(path)]
    )
    assert added.exit_code == 0, added.output
    token = added.output.splitlines()[1]
    assert load_users_file(path)[0] == User("grace", Role.READ, token_hash(token))
    listed = CliRunner().invoke(cli, ["users", "list", "--file", str(path)])
    assert listed.exit_code == 0 and "grace" in listed.output and token not in listed.output
    bad = CliRunner().invoke(cli, ["users", "add", "x y", "--file", str(path)])
    assert bad.exit_code == 2 and "must match" in bad.output
    bad = CliRunner().invoke(cli, ["users", "add", "hopper", "--role", "root", "--file", str(path)])
    assert bad.exit_code == 2 and "one of read, write, admin" in bad.output
    gone = CliRunner().invoke(cli, ["users", "remove", "grace", "--file", str(path)])
    assert gone.exit_code == 0 and load_users_file(path) == []


# --- roles over the API --------------------------------------------------------------------


def test_roles_decide_what_a_bearer_may_do(users: TestClient, people: Any) -> None:
    tokens = people[1]
    # reads are closed: nobody gets 401, everyone with a token reads
    assert users.get("/domains").status_code == 401
    for who in ("reader", "writer", "ada"):
        assert users.get("/domains", headers=bearer(tokens[who])).status_code == 200
    # writes: role write
    r = users.post("/goals", json=GOAL, headers=bearer(tokens["reader"]))
    assert r.status_code == 403 and r.json()["detail"] == (
        "user 'reader1' has role read; this needs write"
    )
    r = users.post("/goals", json=GOAL, headers=bearer(tokens["writer"]))
    assert r.status_code == 202, r.text
    job = users.get(f"/jobs/{r.json()['job_id']}", headers=bearer(tokens["reader"])).json()
    assert job["submitted_by"] == "writer1"
    # admin: archive, rename, webhooks
    for method, path in (("DELETE", "/domains/pantry"), ("GET", "/webhooks")):
        assert users.request(method, path, headers=bearer(tokens["writer"])).status_code == 403
    assert users.get("/webhooks", headers=bearer(tokens["ada"])).status_code == 200
    assert users.get("/domains", headers=bearer("not-a-token")).status_code == 401


def test_cancel_restore_and_aliases_record_who(users: TestClient, people: Any) -> None:
    tokens = people[1]
    services = users.app.state.services  # type: ignore[attr-defined]
    domain = new_domain(services, "who")
    writer, ada = bearer(tokens["writer"]), bearer(tokens["ada"])
    job_id = users.post("/goals", json={**GOAL, "domain": domain}, headers=writer).json()["job_id"]
    r = users.post(f"/jobs/{job_id}/cancel", headers=ada)
    assert r.status_code == 202 and r.json()["cancelled_by"] == "ada"
    assert r.json()["submitted_by"] == "writer1"
    r = users.put(f"/domains/{domain}/aliases/production", json={"version": 1}, headers=writer)
    assert r.status_code == 200 and r.json()["history"][0]["set_by"] == "writer1"
    fork = unique("fork")
    r = users.post(f"/domains/{domain}/fork", json={"name": fork}, headers=ada)
    assert r.status_code == 201 and r.json()["created_by"] == "ada"
    assert users.get(f"/domains/{fork}/versions/1", headers=ada).json()["made_by"] == "ada"


# --- the UI's sign-in ----------------------------------------------------------------------


def test_sign_in_sets_a_strict_http_only_cookie_and_opens_the_pages(
    users: TestClient, people: Any
) -> None:
    assert users.get("/ui/jobs", follow_redirects=False).headers["location"] == (
        "/ui/login?next=/ui/jobs"
    )
    login = users.get("/ui/login?next=/ui/jobs")
    assert login.status_code == 200 and 'name="token"' in login.text
    wrong = users.post("/ui/login", data={"token": "guess", "next": "/ui/jobs"})
    assert wrong.status_code == 401 and "not a token of this service" in wrong.text
    assert SESSION_COOKIE not in users.cookies
    r = users.post(
        "/ui/login", data={"token": people[1]["writer"], "next": "/ui/jobs"}, follow_redirects=False
    )
    cookie = r.headers["set-cookie"]
    assert cookie.startswith(f"{SESSION_COOKIE}=") and people[1]["writer"] not in cookie
    for attribute in ("HttpOnly", "SameSite=strict", "Max-Age=43200", "Path=/"):
        assert attribute.lower() in cookie.lower(), cookie
    page = users.get("/ui/jobs")
    assert page.status_code == 200 and "writer1" in page.text and "sign out" in page.text
    # the cookie opens the API's reads as well (the pages' scripts read the API)
    assert users.get("/domains").status_code == 200


def test_a_write_with_the_cookie_needs_its_csrf_token(users: TestClient, people: Any) -> None:
    csrf = sign_in(users, people[1]["writer"])
    r = users.post("/goals", json=GOAL)
    assert r.status_code == 403 and "CSRF" in r.json()["detail"]
    assert users.post("/goals", json=GOAL, headers={"X-CSRF-Token": "forged"}).status_code == 403
    r = users.post("/goals", json=GOAL, headers={"X-CSRF-Token": csrf})
    assert r.status_code == 202, r.text
    job = users.get(f"/jobs/{r.json()['job_id']}").json()
    assert job["submitted_by"] == "writer1"


def test_a_forged_expired_or_outdated_cookie_is_nobody(
    app_of: Any, people: Any, tmp_path: Path
) -> None:
    client = app_of()
    sign_in(client, people[1]["reader"])
    value = client.cookies[SESSION_COOKIE]
    client.cookies.set(SESSION_COOKIE, value[:-2] + ("AA" if value[-2:] != "AA" else "BB"))
    assert client.get("/domains").status_code == 401  # the signature no longer holds
    # a session lasts METASKILL_SESSION_HOURS
    short = app_of(session_hours=1 / 3600)
    sign_in(short, people[1]["reader"])
    import time

    time.sleep(2.1)
    assert short.get("/domains").status_code == 401
    # a session outlives a restart (same secret), but not its user's token being replaced
    path = tmp_path / "users.toml"
    token = add_user(path, "temp", Role.READ)
    key = SecretStr("k" * 32)
    before = app_of(users_file=path, secret_key=key)
    sign_in(before, token)
    cookie = before.cookies[SESSION_COOKIE]
    again = app_of(users_file=path, secret_key=key)
    again.cookies.set(SESSION_COOKIE, cookie)
    assert again.get("/domains").status_code == 200
    path.unlink()
    add_user(path, "temp", Role.READ)  # a new token for the same name
    after = app_of(users_file=path, secret_key=key)
    after.cookies.set(SESSION_COOKIE, cookie)
    assert after.get("/domains").status_code == 401


def test_sign_out_needs_the_csrf_token_and_ends_the_session(users: TestClient, people: Any) -> None:
    csrf = sign_in(users, people[1]["reader"])
    r = users.post("/ui/logout", data={"csrf": "forged"}, follow_redirects=False)
    assert r.status_code == 403 and users.get("/domains").status_code == 200
    r = users.post("/ui/logout", data={"csrf": csrf}, follow_redirects=False)
    assert r.status_code == 303 and r.headers["location"] == "/ui/login"
    assert users.get("/domains").status_code == 401


def test_sign_in_from_another_site_is_refused_and_next_stays_here(
    users: TestClient, people: Any
) -> None:
    r = users.post(
        "/ui/login",
        data={"token": people[1]["reader"], "next": "/ui/"},
        headers={"Origin": "https://evil.example"},
        follow_redirects=False,
    )
    assert r.status_code == 403 and SESSION_COOKIE not in users.cookies
    for bad in ("https://evil.example/", "//evil.example/ui/", "/ui\\..\\x", "/docs", ""):
        assert safe_next(bad) == "/ui/"
    assert safe_next("/ui/jobs?status=failed") == "/ui/jobs?status=failed"


def test_a_page_the_role_does_not_open_says_so(users: TestClient, people: Any) -> None:
    sign_in(users, people[1]["writer"])
    r = users.get("/ui/webhooks")
    assert r.status_code == 403 and "this needs admin" in r.text


# --- the OpenAPI document ------------------------------------------------------------------


def _ops(spec: dict[str, Any]) -> dict[tuple[str, str], dict[str, Any]]:
    return {(m.upper(), p): op for p, item in spec["paths"].items() for m, op in item.items()}


def test_openapi_security_is_what_is_enforced(
    app_of: Any, users: TestClient, people: Any, settings: Settings
) -> None:
    ops = _ops(users.get("/openapi.json", headers=bearer(people[1]["reader"])).json())
    assert ops[("GET", "/domains")]["security"] == [{"bearer": []}, {"session": []}]
    assert ops[("GET", "/domains")]["x-required-role"] == "read"
    for key in (
        ("POST", "/goals"),
        ("POST", "/jobs/{job_id}/cancel"),
        ("POST", "/domains/{name}/restore"),
    ):
        assert ops[key]["x-required-role"] == "write", key
    for key in (("DELETE", "/domains/{name}"), ("PATCH", "/domains/{name}"), ("POST", "/webhooks")):
        assert ops[key]["x-required-role"] == "admin", key
        assert "role is below admin" in ops[key]["responses"]["403"]["description"]
    assert ops[("GET", "/health")]["security"] == []
    assert ops[("GET", "/scenarios")]["security"] == []
    # an API token only: writes need a user, reads are open
    write_only = app_of(users_file=None, api_token=SecretStr("w" * 20))
    ops = _ops(write_only.get("/openapi.json").json())
    assert ops[("GET", "/domains")]["security"] == []
    assert "401" not in ops[("GET", "/domains")]["responses"]
    assert ops[("POST", "/domains/{name}/restore")]["x-required-role"] == "write"
    # nothing set: nothing enforced, nothing claimed
    with TestClient(create_app(settings, reconciler=False)) as open_app:
        spec = open_app.get("/openapi.json").json()
    assert all(op["security"] == [] for op in _ops(spec).values())
    assert "securitySchemes" not in spec.get("components", {})


# --- archiving and renaming ----------------------------------------------------------------


def test_archive_hides_a_domain_keeps_its_versions_and_takes_no_jobs(
    users: TestClient, people: Any
) -> None:
    ada = bearer(people[1]["ada"])
    services = users.app.state.services  # type: ignore[attr-defined]
    domain = new_domain(services, "arch")
    job = users.post("/goals", json={**GOAL, "domain": domain}, headers=ada).json()["job_id"]
    r = users.delete(f"/domains/{domain}", headers=ada)
    assert r.status_code == 409 and "queued or running" in r.json()["detail"]
    users.post(f"/jobs/{job}/cancel", headers=ada)
    r = users.delete(f"/domains/{domain}", headers=ada)
    assert r.status_code == 200 and r.json()["archived_by"] == "ada" and r.json()["archived_at"]
    names = [d["name"] for d in users.get("/domains?limit=200", headers=ada).json()["items"]]
    assert domain not in names
    every = users.get("/domains?archived=true&limit=200", headers=ada).json()["items"]
    assert domain in [d["name"] for d in every]
    assert users.get(f"/domains/{domain}/versions/1/pddl", headers=ada).status_code == 200
    r = users.post("/goals", json={**GOAL, "domain": domain}, headers=ada)
    assert r.status_code == 409 and "archived" in r.json()["detail"]
    assert users.delete(f"/domains/{domain}", headers=ada).status_code == 200  # nothing more
    assert users.delete("/domains/no-such-domain", headers=ada).status_code == 404


def test_rename_moves_every_record_and_keeps_scene_names(users: TestClient, people: Any) -> None:
    ada = bearer(people[1]["ada"])
    services = users.app.state.services  # type: ignore[attr-defined]
    domain = new_domain(services, "old")
    job = users.post("/goals", json={**GOAL, "domain": domain}, headers=ada).json()["job_id"]
    r = users.patch(f"/domains/{domain}", json={"name": unique("new")}, headers=ada)
    assert r.status_code == 409 and "queued or running" in r.json()["detail"]
    users.post(f"/jobs/{job}/cancel", headers=ada)
    r = users.patch(f"/domains/{domain}", json={"name": "rearrangement"}, headers=ada)
    assert r.status_code == 409 and "reserved" in r.json()["detail"]
    new = unique("new")
    r = users.patch(f"/domains/{domain}", json={"name": new}, headers=ada)
    assert r.status_code == 200 and r.json()["name"] == new
    assert users.get(f"/domains/{domain}", headers=ada).status_code == 404
    assert users.get(f"/jobs/{job}", headers=ada).json()["domain"] == new
    found = users.get("/jobs", params={"domain": new}, headers=ada).json()["items"]
    assert [j["id"] for j in found] == [job]
    assert users.get(f"/domains/{new}/versions/1", headers=ada).status_code == 200
    taken = new_domain(services, "taken")
    r = users.patch(f"/domains/{new}", json={"name": taken}, headers=ada)
    assert r.status_code == 409 and "already exists" in r.json()["detail"]
    r = users.patch(f"/domains/{new}", json={"name": "Bad Name"}, headers=ada)
    assert r.status_code == 422
