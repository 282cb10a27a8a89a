"""Fixtures shared by the test modules."""

from __future__ import annotations

import pytest


@pytest.fixture(scope="session")
def robot():
    """The Panda at the world origin with its top grasp (``Robot`` is frozen: one for all)."""
    from tacit.robots.registry import load_robot

    return load_robot("panda")
