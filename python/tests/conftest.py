"""Shared fixtures: the repository's problem files and one squat solve for all tests."""

from pathlib import Path

import pytest

import ocp

ROOT = Path(__file__).resolve().parents[2]
SQUAT = ROOT / "problems" / "squat.yaml"


@pytest.fixture(scope="session")
def squat() -> "ocp.Solution":
    """problems/squat.yaml as it is (flipped LGR 20 × 3 per phase, tol 1e-8)."""
    return ocp.solve(SQUAT)
