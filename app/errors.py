"""Documented error responses: each route lists the statuses it really returns, with what
each means there. Every error body is `{"detail": ...}`: a message naming the culprit, or for a
schema violation (422) FastAPI's list of field errors."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from app.schemas import ErrorOut

_WORDS = {
    400: "Malformed request (e.g. a body that is not JSON).",
    401: "No user named, or a wrong bearer token (only when the service has tokens or users).",
    404: "No such resource.",
    409: "Conflict with the current state.",
    413: "Request body too large.",
    422: "Invalid input; the message names the culprit.",
    503: "The database or Redis is unavailable.",
}

_ERROR_SCHEMA = ErrorOut.model_json_schema()

#: what a route with a JSON body can get before its own checks
BODY = {
    400: "The body is not valid JSON, or its Content-Length is malformed.",
    413: "The body is larger than METASKILL_MAX_BODY_BYTES (64 KiB by default).",
}
#: what a mutating route gets without the token (when one is configured)
TOKEN = {401: _WORDS[401]}
#: what a read gets without a token when METASKILL_READ_TOKEN is set
READ_TOKEN = {
    401: "No user named, or a wrong bearer token (only when METASKILL_READ_TOKEN or "
    "METASKILL_USERS_FILE is set: reads then need a user)."
}
#: a route that reads or writes the database
DATABASE = {503: "The database is unavailable."}


def errors(meanings: Mapping[int, str]) -> dict[int | str, dict[str, Any]]:
    """OpenAPI `responses` for these statuses, each described by what it means on the route."""
    return {
        code: {"description": text, "content": {"application/json": {"schema": _ERROR_SCHEMA}}}
        for code, text in sorted(meanings.items())
    }


def responses(*codes: int) -> dict[int | str, dict[str, Any]]:
    """OpenAPI `responses` for these statuses with their general meaning."""
    return errors({c: _WORDS[c] for c in codes})


READ = (400, 404, 422, 503)
WRITE = (400, 401, 404, 409, 413, 422, 503)
