"""Fixtures of the Gymnasium env tests (the scenes themselves are in env_cases.py)."""

from __future__ import annotations

import pytest
from env_cases import SOLVER_CONFIGS
from env_cases import tiny_scene as make_tiny_scene


@pytest.fixture
def tiny_scene():
    """The tiny chute of :func:`env_cases.tiny_scene`."""
    return make_tiny_scene()


@pytest.fixture
def env_kwargs(tiny_scene):
    """``env_kwargs(kind, **extra)``: keywords of ``gym.make`` for a tiny-scene env."""

    def kwargs(kind: str, **extra):
        return {"scene": tiny_scene, "solver": kind, "config": SOLVER_CONFIGS[kind], **extra}

    return kwargs
