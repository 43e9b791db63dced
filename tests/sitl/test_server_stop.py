"""A stop signal wakes the plant's wait at once (``qball-ftc run`` waits for the plant)."""

from __future__ import annotations

import os
import signal
import time
from collections.abc import Iterator

import pytest

from sitl.link import UdpServer
from sitl.server import Stop


@pytest.fixture
def stop() -> Iterator[Stop]:
    handlers = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    stop = Stop()
    stop.install()
    try:
        yield stop
    finally:
        stop.close()
        for s, h in handlers.items():
            signal.signal(s, h)


def test_sigterm_ends_a_long_wait_for_traffic(stop: Stop) -> None:
    link = UdpServer.bind("127.0.0.1", 0)
    try:
        t0 = time.monotonic()
        os.kill(os.getpid(), signal.SIGTERM)
        got = link.recv(30.0, stop.wake)  # without the wake: select is retried for 30 s
        waited_s = time.monotonic() - t0
    finally:
        link.close()
    assert stop.requested
    assert got == []
    assert waited_s < 10.0  # generous: the point is that it did not wait the 30 s out
    assert stop.wake is not None
    with pytest.raises(BlockingIOError):  # read empty: the next wait waits again
        stop.wake.recv(64)


def test_closing_puts_back_the_wakeup_fd_it_found() -> None:
    before = signal.set_wakeup_fd(-1)
    handlers = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        stop = Stop()
        stop.install()
        stop.close()
        assert signal.set_wakeup_fd(-1) == -1  # what it found (none)
    finally:
        signal.set_wakeup_fd(before)
        for s, h in handlers.items():
            signal.signal(s, h)


def test_traffic_is_still_received_beside_the_wake(stop: Stop) -> None:
    import socket

    link = UdpServer.bind("127.0.0.1", 0)
    peer = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        peer.sendto(b"frame", link.address)
        got = link.recv(5.0, stop.wake)
    finally:
        peer.close()
        link.close()
    assert [data for data, _ in got] == [b"frame"]
    assert not stop.requested


def test_a_lockstep_plant_polls_only_while_commands_come() -> None:
    """``--poll-us``: the wait after a command polls; after a wait that brought nothing
    (no companion, or one thinking for long) the plant sleeps until traffic comes again."""
    from typing import Any

    import numpy as np

    from sitl.endpoint import PlantEndpoint, TimeMode
    from sitl.plant import Plant
    from sitl.scenario import PlantScenario
    from sitl.server import run

    sc = PlantScenario()
    endpoint = PlantEndpoint(Plant(sc, np.random.default_rng(1)), TimeMode.LOCKSTEP, sc.options)
    arrivals = [[(b"junk", ("127.0.0.1", 1))], [], [], [(b"junk", ("127.0.0.1", 1))], [], []]
    stop = Stop()
    polls: list[float] = []

    class Link:
        def recv(self, timeout_s: float, wake: Any, poll_s: float) -> list[Any]:
            polls.append(poll_s)
            got = arrivals.pop(0)
            stop.requested = not arrivals
            return got

        def send(self, data: bytes, addr: Any) -> None:
            pass

    run(endpoint, Link(), stop, poll_s=0.002)  # type: ignore[arg-type]
    assert polls == [0.0, 0.002, 0.0, 0.0, 0.002, 0.0]
