"""Fixtures of the service tests (helpers live in ``service_cases``)."""

from __future__ import annotations

from collections.abc import Iterator

import pytest
from service_cases import ServerProcess, serve


@pytest.fixture(scope="session")
def live_server(tmp_path_factory) -> Iterator[ServerProcess]:
    """One real server (2 local workers) shared by the end-to-end, load and session tests."""
    with serve(tmp_path_factory.mktemp("live") / "data") as server:
        yield server
