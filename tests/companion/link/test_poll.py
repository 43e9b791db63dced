"""Polling for traffic before sleeping (``--poll-us``): the companion's link and the
plant's, over real loopback sockets. What comes during the poll, or after it while the
wait sleeps, is received; with nothing sent the wait ends at its timeout."""

from __future__ import annotations

import socket
import threading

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
