"""Fixtures of the Python test suite (helpers live in support.py)."""

from __future__ import annotations

import pytest

import contactid
from support import import_pinocchio, load_robot


@pytest.fixture(scope="session")
def pin():
    return import_pinocchio()


@pytest.fixture(scope="session")
def iiwa() -> contactid.Robot:
    return load_robot("iiwa14")
