"""Shared fixtures for ecam's Python tests (run with the repo's venv:
``.venv/bin/python -m pytest tests/python -q``; tools/setup-python.sh creates it)."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

REPO_ROOT = Path(__file__).resolve().parents[2]
NETWORKS_DIR = REPO_ROOT / "networks"
TOOLS_DIR = REPO_ROOT / "tools"

# every folder of networks/ with a road.toml is a network
NETWORK_NAMES = sorted(p.parent.name for p in NETWORKS_DIR.glob("*/road.toml"))
# networks made by netgenerate (no road.toml: ecam derives their road from the .net.xml)
GENERATED_NAMES = sorted(
    p.parent.name for p in NETWORKS_DIR.glob("*/*.net.xml") if not (p.parent / "road.toml").exists()
)


def network_dir(name: str) -> Path:
    return NETWORKS_DIR / name


@pytest.fixture(scope="session")
def repo_root() -> Path:
    return REPO_ROOT


@pytest.fixture(scope="session")
def networks_dir() -> Path:
    return NETWORKS_DIR


@pytest.fixture(scope="session")
def venv_python() -> str:
    """The interpreter running the tests (the venv's when run as documented)."""
    return sys.executable


@pytest.fixture(scope="session")
def sumo_home() -> Path:
    sumo = pytest.importorskip("sumo")
    return Path(sumo.SUMO_HOME)
