"""Fixtures shared by the test modules."""

from __future__ import annotations

import os

import pytest

# pytest-xdist's workers use every core already: one BLAS thread each (NumPy's and IPOPT's
# OpenBLAS read this when they load, in the workers, which inherit it), not a pool per worker
# spinning against the others'
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")


@pytest.fixture(scope="session")
def robot():
    """The Panda at the world origin with its top grasp (``Robot`` is frozen: one for all)."""
    from tacit.robots.registry import load_robot

    return load_robot("panda")
