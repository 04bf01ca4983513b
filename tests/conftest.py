"""Shared fixtures: the paper's reference numbers (copied into tests/data)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

DATA = Path(__file__).parent / "data"


@pytest.fixture(scope="session")
def paper() -> dict:
    """Reference numbers of Cui et al. (2022), Table II and friends."""
    return json.loads((DATA / "paper_2022.json").read_text())
