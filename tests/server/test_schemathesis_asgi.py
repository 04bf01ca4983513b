"""schemathesis's pytest integration over the OpenAPI schema, against the ASGI app in this
process (no workers: jobs stay queued; the test client speaks as host ``testserver``):
every operation, every check, a few examples each.

The run against a real ``granflow serve`` with real ids is ``test_schemathesis.py``; this
one is small enough for every test run and shares its expectations (``SCHEMATHESIS_CONFIG``).
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import schemathesis
from hypothesis import HealthCheck, settings
from schemathesis.config import SchemathesisConfig
from service_cases import SCHEMATHESIS_CONFIG

from server import Settings, create_app

_APP = create_app(Settings(data_dir=Path(tempfile.mkdtemp(prefix="granflow-schemathesis-")), workers=1,
                           max_sessions=1, allowed_hosts=["testserver"]))
_ID = "0" * 32
_CONFIG = SchemathesisConfig.from_str(SCHEMATHESIS_CONFIG.format(examples=5, job_id=_ID, session_id=_ID, sweep_id=_ID))


async def _queue_only(scope, receive, send):  # no lifespan: no workers start, jobs stay queued
    if scope["type"] != "lifespan":
        await _APP(scope, receive, send)


# creating a session starts a solver process (seconds): the run against a real server covers it
schema = schemathesis.openapi.from_asgi("/openapi.json", _queue_only, config=_CONFIG).exclude(
    method="POST", path="/v1/sessions")


@schema.parametrize()
@settings(max_examples=5, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
def test_every_operation_answers_as_its_schema_says(case):
    case.call_and_validate(timeout=60)
