"""sitl_mock.scheduling: the waits of both loops and the paced garbage collector."""

from __future__ import annotations

import gc
import socket
import time

import pytest

from sitl_mock.scheduling import PacedCollector, wait_readable


@pytest.fixture
def pair():
    rx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    rx.bind(("127.0.0.1", 0))
    tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    yield rx, tx
    rx.close()
    tx.close()


@pytest.mark.parametrize("spin", [False, True])
def test_wait_readable_returns_on_data_and_times_out_without(pair, spin):
    rx, tx = pair
    t0 = time.monotonic()
    assert wait_readable([rx], 0.05, spin) == []
    assert time.monotonic() - t0 >= 0.049
    tx.sendto(b"x", rx.getsockname())
    t0 = time.monotonic()
    assert wait_readable([rx], 5.0, spin) == [rx]
    assert time.monotonic() - t0 < 1.0  # the datagram, not the timeout, ended the wait
    assert wait_readable([rx.fileno()], 0.0, spin) == [rx.fileno()]


@pytest.mark.parametrize("spin", [False, True])
def test_wait_readable_on_a_closed_socket_reads_nothing(spin):
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.close()
    assert wait_readable([s], 0.01, spin) == []


class _Cycle:
    def __init__(self) -> None:
        self.me = self


def test_paced_collector_collects_only_when_idle_and_restores():
    was = gc.isenabled()
    frozen = gc.get_freeze_count()
    with PacedCollector() as collector:
        assert not gc.isenabled()
        assert gc.get_freeze_count() > frozen  # what existed is frozen
        before = gc.get_stats()[0]["collections"]
        for _ in range(3 * gc.get_threshold()[0]):
            _Cycle()  # cyclic garbage that only the collector frees
        assert gc.get_stats()[0]["collections"] == before  # nothing ran by itself
        collector.idle()
        assert gc.get_stats()[0]["collections"] == before + 1
        assert gc.get_count()[0] < gc.get_threshold()[0]
        collector.idle()  # nothing due: no collection
        assert gc.get_stats()[0]["collections"] == before + 1
    assert gc.isenabled() == was
    assert gc.get_freeze_count() == 0
