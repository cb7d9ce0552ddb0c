"""Shared fixtures of the io tests: one short simulated run per session."""

from __future__ import annotations

import pytest

from trackmpc.scenario.run import run


@pytest.fixture(scope="session")
def paper_run():
    """5 s of the paper-sim scenario (seeded), the log every MCAP test writes."""
    return run("paper-sim", duration_s=5).log
