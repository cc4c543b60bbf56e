"""Webhooks: the service's events as HMAC-signed POSTs to the receivers a lab registers.

`emit(session, event, payload)` records one delivery per active webhook subscribed to `event`,
in the caller's transaction (a version and its `version.created` delivery exist together).
`deliver_due(sessions)` (the API's reconciler calls it every tick) POSTs what is due: the body is
the JSON `{"event", "id", "at", "payload"}`; `X-Metaskill-Event` names the event,
`X-Metaskill-Delivery` the delivery, `X-Metaskill-Signature` is `sha256=` and the hex HMAC-SHA256
of the body with the webhook's secret. A 2xx answer delivers it; anything else (an error, a
timeout) is tried again after 1, 2, 4, 8, ... seconds, `MAX_ATTEMPTS` times in all, then the
delivery is `failed`. Every try is recorded (`GET /webhooks/{id}/deliveries`, the UI). Several
API processes send from one database: a sender claims each due delivery (moves its `next_at`
past the try's timeout, only if no other sender did) before it POSTs, so a try is made once.
"""

from __future__ import annotations

import hashlib
import hmac
import json
import logging
import secrets
from datetime import timedelta
from typing import Any

from sqlalchemy import select, update
from sqlalchemy.orm import Session, sessionmaker

from domains_store.db.models import Webhook, WebhookDelivery, utcnow

log = logging.getLogger(__name__)

EVENTS = ("version.created", "alias.moved", "job.finished", "domain.archived", "domain.renamed")
MAX_ATTEMPTS = 6
#: seconds before the second try; each later one waits twice as long
FIRST_RETRY_S = 1.0
#: deliveries sent per call of `deliver_due`
BATCH = 50


def new_secret() -> str:
    return secrets.token_hex(24)


def signature(secret: str, body: bytes) -> str:
    """`sha256=<hex HMAC-SHA256 of body>`: what a receiver recomputes with its secret."""
    return "sha256=" + hmac.new(secret.encode(), body, hashlib.sha256).hexdigest()


def emit(session: Session, event: str, payload: dict[str, Any]) -> int:
    """Record `event` for every active webhook subscribed to it (the caller commits); how many."""
    hooks = session.scalars(select(Webhook).where(Webhook.active.is_(True))).all()
    n = 0
    for hook in hooks:
        if event in (hook.events or []):
            session.add(WebhookDelivery(webhook_id=hook.id, event=event, payload=payload))
            n += 1
    return n


def body_of(delivery: WebhookDelivery) -> bytes:
    return json.dumps(
        {
            "event": delivery.event,
            "id": delivery.id,
            "at": delivery.created_at.isoformat() if delivery.created_at else None,
            "payload": delivery.payload,
        },
        sort_keys=True,
        default=str,
    ).encode()


def deliver_due(sessions: sessionmaker[Session], timeout_s: float = 5.0) -> int:
    """POST every delivery that is due (see the module docstring); how many were tried."""
    import httpx

    now = utcnow()
    with sessions() as s:
        due = s.execute(
            select(WebhookDelivery, Webhook)
            .join(Webhook, Webhook.id == WebhookDelivery.webhook_id)
            .where(WebhookDelivery.status == "pending", WebhookDelivery.next_at <= now)
            .order_by(WebhookDelivery.id)
            .limit(BATCH)
        ).all()
        jobs = [(d.id, d.next_at, hook.url, hook.secret, d.event, body_of(d)) for d, hook in due]
    claimed = []
    for delivery_id, seen_at, url, secret, event, body in jobs:
        if _claim(sessions, delivery_id, seen_at, timeout_s):
            claimed.append((delivery_id, url, secret, event, body))
    for delivery_id, url, secret, event, body in claimed:
        status: int | None = None
        error = ""
        try:
            r = httpx.post(
                url,
                content=body,
                timeout=timeout_s,
                headers={
                    "Content-Type": "application/json",
                    "X-Metaskill-Event": event,
                    "X-Metaskill-Delivery": str(delivery_id),
                    "X-Metaskill-Signature": signature(secret, body),
                },
            )
            status = r.status_code
            if not 200 <= status < 300:
                error = f"answered {status}"
        except (httpx.HTTPError, httpx.InvalidURL, ValueError) as exc:
            # a receiver that cannot be reached is its deliveries' failure, never the sender's
            error = f"{type(exc).__name__}: {exc}"
        with sessions() as s:
            d = s.get(WebhookDelivery, delivery_id)
            if d is None:
                continue
            d.attempts += 1
            d.last_status = status
            d.last_error = error[:2000]
            if not error:
                d.status, d.delivered_at = "delivered", utcnow()
            elif d.attempts >= MAX_ATTEMPTS:
                d.status = "failed"
                log.warning("webhook delivery %d failed for good: %s", delivery_id, error)
            else:
                wait = FIRST_RETRY_S * 2 ** (d.attempts - 1)
                d.next_at = utcnow() + timedelta(seconds=wait)
            s.commit()
    return len(claimed)


def _claim(
    sessions: sessionmaker[Session], delivery_id: int, seen_at: Any, timeout_s: float
) -> bool:
    """Take delivery `delivery_id` for one try: True if its `next_at` was still `seen_at` (no
    other sender took it since it was read) and is now past the try's timeout, so that no
    other sender finds it due while this one POSTs (and one that dies mid-try leaves it to be
    tried again then)."""
    lease = utcnow() + timedelta(seconds=timeout_s + 5.0)
    with sessions() as s:
        done = s.execute(
            update(WebhookDelivery)
            .where(
                WebhookDelivery.id == delivery_id,
                WebhookDelivery.status == "pending",
                WebhookDelivery.next_at == seen_at,
            )
            .values(next_at=lease)
            .execution_options(synchronize_session=False)
        )
        s.commit()
        return bool(getattr(done, "rowcount", 0) == 1)
