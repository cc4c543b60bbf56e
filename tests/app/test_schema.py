"""schemathesis over the OpenAPI schema: every response is documented and conforms, and no
input makes the service fail (bounded: a few dozen examples per operation)."""

from __future__ import annotations

from typing import Any

import pytest
import schemathesis
from hypothesis import HealthCheck, settings
from pydantic import SecretStr
from schemathesis.specs.openapi import checks

from app.main import create_app
from domains_store.settings import Settings

TOKEN = "schema-token"


@pytest.fixture(scope="module")
def api(settings: Settings) -> Any:
    return create_app(settings.model_copy(update={"api_token": SecretStr(TOKEN)}), reconciler=False)


schema = schemathesis.pytest.from_fixture("api_schema")


@pytest.fixture(scope="module")
def api_schema(api: Any) -> Any:
    return schemathesis.openapi.from_asgi("/openapi.json", api)


@schema.parametrize()
@settings(
    max_examples=30,
    deadline=None,
    suppress_health_check=list(HealthCheck),
    derandomize=True,
)
def test_api_conforms_to_its_schema(case: Any) -> None:
    # Schema-valid goals may still name unknown scenes, predicates or objects, which the API
    # rejects with a documented 422 by design; so "positive data acceptance" cannot hold.
    case.call_and_validate(
        headers={"Authorization": f"Bearer {TOKEN}"},
        excluded_checks=[checks.positive_data_acceptance],
    )
