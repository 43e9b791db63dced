"""Polling for traffic before sleeping (``--poll-us``): the companion's link and the
plant's, over real loopback sockets. What comes during the poll, or after it while the
wait sleeps, is received; with nothing sent the wait ends at its timeout."""

from __future__ import annotations

import socket
import threading
import time

import pytest

from companion.link.udp import UdpClientLink
from sitl.link import UdpServer


def _later(delay_s: float, data: bytes, sock: socket.socket, addr: tuple[str, int]) -> None:
    threading.Timer(delay_s, sock.sendto, (data, addr)).start()


@pytest.mark.parametrize("delay_s", [0.005, 0.2])  # within the poll, after it
def test_the_companion_link_takes_what_comes_while_it_polls_or_sleeps(delay_s: float) -> None:
    peer = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    peer.bind(("127.0.0.1", 0))
    link = UdpClientLink("127.0.0.1", peer.getsockname()[1])
    link.poll_s = 0.05
    try:
        link.send(b"hello")
        _, link_addr = peer.recvfrom(64)
        _later(delay_s, b"state", peer, link_addr)
        assert link.recv(10.0) == [b"state"]  # one wait: it polls, then sleeps until it comes
        assert link.recv(0.01) == []  # nothing more: the wait ends at its timeout
    finally:
        link.close()
        peer.close()


@pytest.mark.parametrize("delay_s", [0.005, 0.2])
def test_the_plant_link_takes_what_comes_while_it_polls_or_sleeps(delay_s: float) -> None:
    plant = UdpServer.bind("127.0.0.1", 0)
    client = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    client.bind(("127.0.0.1", 0))
    try:
        _later(delay_s, b"command", client, plant.address)
        assert plant.recv(10.0, None, poll_s=0.05) == [(b"command", client.getsockname())]
        assert plant.recv(0.01, None, poll_s=0.02) == []
    finally:
        plant.close()
        client.close()


def test_a_poll_is_part_of_the_wait_not_added_to_it() -> None:
    """A 2 s poll inside a 0.8 s wait ends with the wait, on both links (generous bound:
    the wait and the poll, or the wait twice, would be 1.6 s or more)."""
    peer = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    peer.bind(("127.0.0.1", 0))
    link = UdpClientLink("127.0.0.1", peer.getsockname()[1])
    link.poll_s = 2.0
    plant = UdpServer.bind("127.0.0.1", 0)
    try:
        for wait in (lambda: link.recv(0.8), lambda: plant.recv(0.8, None, poll_s=2.0)):
            t0 = time.monotonic()
            assert wait() == []
            assert time.monotonic() - t0 < 1.5
    finally:
        link.close()
        plant.close()
        peer.close()


def test_a_signal_ends_the_plants_poll() -> None:
    """The plant's wake socket (a signal arrived) ends a poll as it ends a sleep."""
    plant = UdpServer.bind("127.0.0.1", 0)
    wake, notify = socket.socketpair()
    try:
        wake.setblocking(False)
        threading.Timer(0.05, notify.send, (b"x",)).start()
        t0 = time.monotonic()
        assert plant.recv(10.0, wake, poll_s=2.0) == []
        assert time.monotonic() - t0 < 1.5
    finally:
        plant.close()
        wake.close()
        notify.close()
