"""Fixtures that start ``sitl-mock`` as a separate process on free loopback ports."""

from __future__ import annotations

import os

os.environ.setdefault("MAVLINK20", "1")

from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

from sitl_mock.process import MockProcess


@pytest.fixture
def mock_factory() -> Iterator[Callable[..., MockProcess]]:
    """Start mocks with ``mock_factory(*args)``; every one is stopped at teardown."""
    started: list[MockProcess] = []

    def factory(*extra: str, log_dir: Path | None = None) -> MockProcess:
        mock = MockProcess(*extra, log_dir=log_dir)
        started.append(mock)
        return mock

    try:
        yield factory
    finally:
        for mock in started:
            mock.stop()
