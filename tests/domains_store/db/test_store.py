"""The versioned store: commits, de-duplication, rebase of concurrent commits, restore, diff,
migrations."""

from __future__ import annotations

import threading
import uuid
from dataclasses import replace

import pytest
from sqlalchemy import create_engine, inspect, text
from sqlalchemy.engine import make_url
from sqlalchemy.orm import Session, sessionmaker

from domains_store.db import make_engine, make_sessionmaker
from domains_store.db.diff import RebaseConflict, changes, pddl_diff, rebase
from domains_store.db.engine import downgrade, upgrade
from domains_store.db.store import (
    commit_version,
    ensure_domain,
    get_domain,
    head_version,
    list_versions,
    load_kb,
    restore_version,
)
from domains_store.model import Action, KnowledgeBase, MetaAction, MetaStep, Param, neg, pos
from domains_store.serialize import content_hash
from scenarios.knowledge import initial_kb


@pytest.fixture(scope="module")
def sessions(database_url: str) -> sessionmaker[Session]:
    return make_sessionmaker(make_engine(database_url))


def pantry() -> KnowledgeBase:
    kb = initial_kb("pantry")
    assert kb is not None
    return kb


def with_meta(kb: KnowledgeBase, name: str, effect: str = "inside") -> KnowledgeBase:
    """`kb` plus a meta-action `name` (grasp then put-in) with an effect on `effect`."""
    action = Action(
        name,
        (Param("?i", "item"), Param("?c", "container")),
        (pos("on-shelf", "?i"),),
        (pos(effect, "?c", "?i") if effect == "inside" else pos(effect, "?i"),),
    )
    steps = (
        MetaStep("grasp", (("?obj", "?i"),)),
        MetaStep("put-in", (("?i", "?i"), ("?c", "?c"))),
    )
    return replace(kb, domain=kb.domain.with_meta_action(MetaAction(action, steps)))


def new_domain(sessions: sessionmaker[Session]) -> str:
    name = f"d-{uuid.uuid4().hex[:8]}"
    with sessions() as s:
        ensure_domain(s, name, "pantry")
    r = commit_version(sessions, name, pantry(), base_number=None, message="initial")
    assert (r.number, r.created) == (1, True)
    return name


def head_kb(sessions: sessionmaker[Session], name: str) -> KnowledgeBase:
    with sessions() as s:
        v = head_version(s, get_domain(s, name))
        assert v is not None
        return load_kb(v)


def test_identical_content_is_not_stored_twice(sessions: sessionmaker[Session]) -> None:
    name = new_domain(sessions)
    kb = with_meta(pantry(), "put-inside-1")
    assert commit_version(sessions, name, kb, base_number=1).number == 2
    again = commit_version(sessions, name, kb, base_number=1)
    assert (again.number, again.created) == (2, False)
    # The same content built in another order hashes the same and is not stored either.
    reordered = replace(kb, objects=tuple(reversed(kb.objects)))
    assert content_hash(reordered) == content_hash(kb)
    assert commit_version(sessions, name, reordered, base_number=2).created is False


def test_two_jobs_from_the_same_parent_both_land(sessions: sessionmaker[Session]) -> None:
    name = new_domain(sessions)
    a = commit_version(sessions, name, with_meta(pantry(), "put-a"), base_number=1, job_id="a")
    b = commit_version(
        sessions, name, with_meta(pantry(), "put-b", "holding"), base_number=1, job_id="b"
    )
    assert (a.number, a.rebased, b.number, b.rebased) == (2, False, 3, True)
    assert b.changes["meta_actions"]["added"] == ["put-b"]
    names = {m.name for m in head_kb(sessions, name).domain.meta_actions}
    assert names == {"put-a", "put-b"}
    with sessions() as s:
        rows = list_versions(s, get_domain(s, name), newest_first=False)
    assert [(n, p, j) for n, p, _, j, _, _, _ in rows] == [
        (1, None, None),
        (2, 1, "a"),
        (3, 2, "b"),
    ]


def test_concurrent_commits_all_land_once(sessions: sessionmaker[Session]) -> None:
    name = new_domain(sessions)
    n = 6
    barrier = threading.Barrier(n)
    results = []
    errors: list[BaseException] = []

    def job(i: int) -> None:
        try:
            barrier.wait()
            kb = with_meta(pantry(), f"put-{i}")
            results.append(commit_version(sessions, name, kb, base_number=1, job_id=f"j{i}"))
        except BaseException as exc:
            errors.append(exc)

    threads = [threading.Thread(target=job, args=(i,)) for i in range(n)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not errors
    assert sorted(r.number for r in results) == list(range(2, 2 + n))
    assert all(r.created for r in results)
    names = sorted(m.name for m in head_kb(sessions, name).domain.meta_actions)
    assert names == sorted(f"put-{i}" for i in range(n))


def test_same_name_different_content_is_renamed_not_lost(sessions: sessionmaker[Session]) -> None:
    name = new_domain(sessions)
    commit_version(sessions, name, with_meta(pantry(), "learned-1"), base_number=1)
    r = commit_version(sessions, name, with_meta(pantry(), "learned-1", "holding"), base_number=1)
    assert r.created and r.rebased
    metas = {m.name: m for m in head_kb(sessions, name).domain.meta_actions}
    assert set(metas) == {"learned-1", "learned-1-r2"}
    assert metas["learned-1-r2"].action.effects[0].atom.predicate == "holding"


def test_rebase_conflict_when_removed_and_changed() -> None:
    base = with_meta(pantry(), "x")
    theirs = with_meta(pantry(), "x", "holding")  # changed x
    ours = pantry()  # removed x
    with pytest.raises(RebaseConflict):
        rebase(base, theirs, ours)


def test_restore_and_diff(sessions: sessionmaker[Session]) -> None:
    name = new_domain(sessions)
    commit_version(sessions, name, with_meta(pantry(), "put-a"), base_number=1)
    r = restore_version(sessions, name, 1)
    assert (r.number, r.created) == (3, True)
    assert r.changes["meta_actions"]["removed"] == ["put-a"]
    assert content_hash(head_kb(sessions, name)) == content_hash(pantry())
    assert restore_version(sessions, name, 1).created is False  # already the head
    ch = changes(pantry(), with_meta(pantry(), "put-a"))
    assert ch["meta_actions"] == {"added": ["put-a"], "removed": [], "changed": []}
    assert ch["summary"] == ["added meta-action put-a"]
    text_diff = pddl_diff(pantry(), with_meta(pantry(), "put-a"))
    assert "+  (:action put-a" in text_diff
    assert "-  (:action" not in text_diff


def test_changed_action_fields_are_named() -> None:
    kb = pantry()
    put_in = kb.domain.action("put-in")
    fixed = replace(put_in, effects=(*put_in.effects, pos("inside", "?c", "?i")))
    kb2 = replace(
        kb,
        domain=replace(
            kb.domain, actions=tuple(fixed if a.name == "put-in" else a for a in kb.domain.actions)
        ),
    )
    ch = changes(kb, kb2)
    assert ch["actions"]["changed"] == [
        {"name": "put-in", "fields": ["effects"], "added_effects": ["(inside ?c ?i)"]}
    ]
    assert ch["summary"] == ["changed action put-in: added effect (inside ?c ?i)"]
    # a refinement shows the precondition it added
    guarded = replace(put_in, preconditions=(*put_in.preconditions, neg("inside", "?c", "?i")))
    kb3 = replace(
        kb,
        domain=replace(
            kb.domain,
            actions=tuple(guarded if a.name == "put-in" else a for a in kb.domain.actions),
        ),
    )
    assert changes(kb, kb3)["summary"] == [
        "changed action put-in: added precondition (not (inside ?c ?i))"
    ]


def test_migrations_down_and_up(database_url: str, tmp_path) -> None:  # type: ignore[no-untyped-def]
    if database_url.startswith("sqlite"):
        url = f"sqlite:///{tmp_path / 'm.sqlite'}"
        admin = None
    else:
        scratch = f"metaskill_m_{uuid.uuid4().hex[:8]}"
        admin = create_engine(database_url, isolation_level="AUTOCOMMIT")
        with admin.connect() as conn:
            conn.execute(text(f'CREATE DATABASE "{scratch}"'))
        url = make_url(database_url).set(database=scratch).render_as_string(hide_password=False)
    try:
        upgrade(url)
        eng = create_engine(url)
        tables = set(inspect(eng).get_table_names())
        assert {"domains", "domain_versions", "jobs", "demonstrations"} <= tables
        eng.dispose()
        downgrade(url, "base")
        eng = create_engine(url)
        assert "domain_versions" not in set(inspect(eng).get_table_names())
        eng.dispose()
        upgrade(url)
        upgrade(url)  # idempotent
    finally:
        if admin is not None:
            with admin.connect() as conn:
                conn.execute(text(f'DROP DATABASE IF EXISTS "{scratch}" WITH (FORCE)'))
            admin.dispose()
