"""Documented error responses: every route lists the statuses it can return."""

from __future__ import annotations

from typing import Any

from app.schemas import ErrorOut

_WORDS = {
    400: "Malformed request (e.g. a body that is not JSON).",
    401: "Missing or wrong bearer token (only when METASKILL_API_TOKEN is set).",
    404: "No such resource.",
    409: "Conflict with the current state.",
    413: "Request body too large.",
    415: "Unsupported media type.",
    422: "Invalid input; the message names the culprit.",
    503: "The database or Redis is unavailable.",
}


_ERROR_SCHEMA = ErrorOut.model_json_schema()


def responses(*codes: int) -> dict[int | str, dict[str, Any]]:
    """OpenAPI `responses` for these error codes: `{"detail": ...}` as JSON (for 422 the
    detail is a message, or FastAPI's list of field errors)."""
    out: dict[int | str, dict[str, Any]] = {}
    for c in codes:
        out[c] = {
            "description": _WORDS[c],
            "content": {"application/json": {"schema": _ERROR_SCHEMA}},
        }
    return out


READ = (400, 404, 422, 503)
WRITE = (400, 401, 404, 409, 413, 415, 422, 503)
