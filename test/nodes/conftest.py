"""Fixtures of the node tests."""

from __future__ import annotations

import pytest


@pytest.fixture()
def make_rig():
    """Factory of can_bridge test rigs (``test_can_bridge.Rig``), all closed at the end of the test."""
    from test_can_bridge import Rig

    rigs: list[Rig] = []

    def make(**kwargs) -> Rig:
        rigs.append(Rig(**kwargs))
        return rigs[-1]

    yield make
    for r in rigs:
        r.close()
