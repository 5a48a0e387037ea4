"""Shared fixtures: one headless PyBullet client per test that needs it."""

from __future__ import annotations

import sys
from pathlib import Path

import pybullet as p
import pytest

# allow running the tests from a checkout without installing the plugin
_SRC = Path(__file__).resolve().parents[1] / "src"
if str(_SRC) not in sys.path:
    sys.path.insert(0, str(_SRC))


@pytest.fixture
def cid():
    from lfdkit_tiago.sim import connect

    c = connect()
    yield c
    p.disconnect(c)
