"""The plant's run loops: lockstep (driven by commands) and real time (200 Hz wall clock)."""

from __future__ import annotations

import signal
import socket
import time
from types import FrameType

from sitl.endpoint import Outgoing, PlantEndpoint, TimeMode
from sitl.link import UdpServer

HOUSEKEEPING_PERIOD_S = 0.05
SPIN_S = 0.0003  # sleep to the deadline minus this, then spin: halves lateness p99


class Stop:
    """Set by SIGINT/SIGTERM so the loop ends cleanly and reports.

    A signal also wakes the loop's wait (``wake``, the signal module's wakeup socket):
    Python retries an interrupted ``select`` to its timeout, so without it a lockstep
    plant told to stop idled up to :data:`HOUSEKEEPING_PERIOD_S` more (``qball-ftc run``
    waits for it after every flight)."""

    def __init__(self) -> None:
        self.requested = False
        self.wake: socket.socket | None = None

    def install(self) -> None:
        signal.signal(signal.SIGINT, self._handle)
        signal.signal(signal.SIGTERM, self._handle)
        self.wake, notify = socket.socketpair()
        self.wake.setblocking(False)
        notify.setblocking(False)
        self._notify = notify  # kept open: the signal module writes to it
        self._previous_fd = signal.set_wakeup_fd(notify.fileno(), warn_on_full_buffer=False)

    def close(self) -> None:
        """Stop waking on signals and close the wakeup socket (the handlers stay)."""
        if self.wake is not None:
            signal.set_wakeup_fd(self._previous_fd)
            self.wake.close()
            self._notify.close()
            self.wake = None

    def _handle(self, signum: int, frame: FrameType | None) -> None:
        self.requested = True


def _send_all(link: UdpServer, out: Outgoing) -> None:
    for data, addr in out:
        link.send(data, addr)


def run(endpoint: PlantEndpoint, link: UdpServer, stop: Stop, poll_s: float = 0.0) -> None:
    """Serve until ``stop`` is requested. ``poll_s`` (lockstep): how long to poll for the
    next command before sleeping (:meth:`UdpServer.recv`)."""
    if endpoint.mode is TimeMode.LOCKSTEP:
        _run_lockstep(endpoint, link, stop, poll_s)
    else:
        _run_realtime(endpoint, link, stop)


def _run_lockstep(endpoint: PlantEndpoint, link: UdpServer, stop: Stop, poll_s: float) -> None:
    """Answer commands; poll for the next one (``poll_s``) only while they come: an idle
    plant sleeps."""
    next_house = 0.0
    polling = False
    while not stop.requested:
        got = link.recv(HOUSEKEEPING_PERIOD_S, stop.wake, poll_s if polling else 0.0)
        polling = bool(got)
        for data, addr in got:
            _send_all(link, endpoint.on_datagram(data, addr, time.monotonic()))
        now = time.monotonic()
        if now >= next_house:
            next_house = now + HOUSEKEEPING_PERIOD_S
            _send_all(link, endpoint.on_tick(now))


def _run_realtime(endpoint: PlantEndpoint, link: UdpServer, stop: Stop) -> None:
    period = endpoint.plant.params.control_period_s
    deadline = time.monotonic() + period
    while not stop.requested:
        while True:
            now = time.monotonic()
            for data, addr in link.recv(deadline - now - SPIN_S, stop.wake):
                _send_all(link, endpoint.on_datagram(data, addr, time.monotonic()))
            if time.monotonic() >= deadline - SPIN_S:
                break
        while time.monotonic() < deadline:
            pass
        _send_all(link, endpoint.on_tick(deadline))
        deadline += period
        if (
            time.monotonic() > deadline + 10 * period
        ):  # stalled (suspended?): do not sprint to catch up
            deadline = time.monotonic() + period
