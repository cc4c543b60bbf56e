"""Webhooks: register receivers of the service's events, see how their deliveries went."""

from __future__ import annotations

from datetime import datetime
from typing import Annotated, Any, Literal

from fastapi import APIRouter, HTTPException, Path, Query, Response
from pydantic import BaseModel, ConfigDict, Field, field_validator
from sqlalchemy import select

from app.deps import AdminOnly, SessionDep
from app.errors import BODY, DATABASE, TOKEN, errors
from domains_store.db.models import Webhook, WebhookDelivery
from domains_store.db.webhooks import new_secret

router = APIRouter(prefix="/webhooks", tags=["webhooks"], dependencies=[AdminOnly])

EventName = Literal[
    "version.created", "alias.moved", "job.finished", "domain.archived", "domain.renamed"
]
ALL_EVENTS: tuple[EventName, ...] = (
    "version.created",
    "alias.moved",
    "job.finished",
    "domain.archived",
    "domain.renamed",
)
HookId = Annotated[int, Path(ge=1, le=2**31 - 1, description="Webhook.")]


class WebhookIn(BaseModel):
    """A receiver: where to POST, which events, and the secret to sign them with (default: one
    made for it, shown once in the answer)."""

    model_config = ConfigDict(extra="forbid")
    url: str = Field(pattern=r"^https?://[!-~]{1,2000}$", description="http(s) address.")
    events: list[EventName] = Field(default_factory=lambda: list(ALL_EVENTS), min_length=1)
    secret: str | None = Field(
        default=None,
        pattern=r"^[!-~]{16,200}$",
        description="16 to 200 printable ASCII characters.",
    )

    @field_validator("url")
    @classmethod
    def _an_address_httpx_can_post_to(cls, url: str) -> str:
        # checked here, so a bad host is a 422 now and not a sender's failure later
        import httpx

        try:
            parsed = httpx.URL(url)
        except (httpx.InvalidURL, ValueError) as exc:
            raise ValueError(f"not an address: {exc}") from None
        if parsed.scheme not in ("http", "https") or not parsed.host:
            raise ValueError("an http(s) address with a host is needed")
        return url


class WebhookOut(BaseModel):
    id: int
    url: str
    events: list[str]
    active: bool
    created_at: datetime
    secret: str | None = Field(
        default=None, description="Only in the answer to its creation: keep it to check signatures."
    )


class DeliveryOut(BaseModel):
    id: int
    event: str
    status: str = Field(description="pending (tried again later), delivered or failed.")
    attempts: int
    last_status: int | None
    last_error: str
    next_at: datetime
    created_at: datetime
    delivered_at: datetime | None
    payload: dict[str, Any]


def _out(hook: Webhook, secret: str | None = None) -> WebhookOut:
    return WebhookOut(
        id=hook.id,
        url=hook.url,
        events=list(hook.events or []),
        active=hook.active,
        created_at=hook.created_at,
        secret=secret,
    )


@router.post(
    "",
    status_code=201,
    response_model=WebhookOut,
    responses=errors({**BODY, **TOKEN, 422: "A bad address, event or secret.", **DATABASE}),
)
def create_webhook(body: WebhookIn, session: SessionDep) -> WebhookOut:
    """Register a receiver. Each event is POSTed as JSON `{event, id, at, payload}` with
    `X-Metaskill-Signature: sha256=<HMAC-SHA256 of the body with the secret>`; a non-2xx
    answer is tried again with backoff (1, 2, 4, ... s; six tries)."""
    secret = body.secret or new_secret()
    hook = Webhook(url=body.url, secret=secret, events=list(dict.fromkeys(body.events)))
    session.add(hook)
    session.commit()
    return _out(hook, secret)


@router.get("", response_model=list[WebhookOut], responses=errors({**TOKEN, **DATABASE}))
def list_webhooks(session: SessionDep) -> list[WebhookOut]:
    """The receivers (without their secrets)."""
    return [_out(h) for h in session.scalars(select(Webhook).order_by(Webhook.id)).all()]


@router.delete(
    "/{hook_id}",
    status_code=204,
    responses=errors({**TOKEN, 404: "No such webhook.", **DATABASE}),
)
def delete_webhook(hook_id: HookId, session: SessionDep) -> Response:
    """Remove a receiver and its delivery log."""
    hook = session.get(Webhook, hook_id)
    if hook is None:
        raise HTTPException(404, f"no webhook {hook_id}")
    session.delete(hook)
    session.commit()
    return Response(status_code=204)


@router.get(
    "/{hook_id}/deliveries",
    response_model=list[DeliveryOut],
    responses=errors({**TOKEN, 404: "No such webhook.", **DATABASE}),
)
def list_deliveries(
    hook_id: HookId,
    session: SessionDep,
    limit: Annotated[int, Query(ge=1, le=500)] = 50,
) -> list[DeliveryOut]:
    """The receiver's deliveries, newest first: what was sent, how many tries, the last answer."""
    if session.get(Webhook, hook_id) is None:
        raise HTTPException(404, f"no webhook {hook_id}")
    rows = session.scalars(
        select(WebhookDelivery)
        .where(WebhookDelivery.webhook_id == hook_id)
        .order_by(WebhookDelivery.id.desc())
        .limit(limit)
    ).all()
    return [
        DeliveryOut(
            id=d.id,
            event=d.event,
            status=d.status,
            attempts=d.attempts,
            last_status=d.last_status,
            last_error=d.last_error,
            next_at=d.next_at,
            created_at=d.created_at,
            delivered_at=d.delivered_at,
            payload=d.payload,
        )
        for d in rows
    ]
