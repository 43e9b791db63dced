"""The ground-station port sends only to peers that sent it a frame it takes: junk from
any number of sources cannot push a genuine ground station off it (real UDP, loopback)."""

from __future__ import annotations

import hashlib
import socket
import time

import pytest

from companion.link import codec
from companion.link.ground_station import GroundStation
from companion.link.udp import PEER_LIMIT, UdpServerLink

KEY = hashlib.sha256(b"ground station key").digest()


def udp() -> socket.socket:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    s.settimeout(0.3)
    return s


def heard(s: socket.socket) -> bool:
    try:
        s.recv(65535)
    except TimeoutError:
        return False
    return True


def heartbeat(c: codec.Codec) -> bytes:
    frame: bytes = c.heartbeat_encode(6, 8, 0, 0, 4).pack(c)
    return frame


@pytest.mark.parametrize("signed", [False, True])
def test_junk_and_strangers_do_not_evict_the_ground_station(signed: bool) -> None:
    link = UdpServerLink("127.0.0.1", 0)
    port = GroundStation(link, KEY if signed else None)
    gcs, mine = udp(), codec.new_codec(255, 190)
    if signed:
        codec.enable_signing(mine, KEY, 5, lambda msg_id: True)
    gcs.sendto(heartbeat(mine), link.address)
    strangers = [udp() for _ in range(PEER_LIMIT + 2)]
    for k, s in enumerate(strangers):
        # junk, and (with signing on) an unsigned heartbeat: neither makes a peer
        data = heartbeat(codec.new_codec(255, 100 + k)) if signed else b"\xfd\x09junk" * 5
        s.sendto(data, link.address)
    time.sleep(0.1)  # loopback delivers at once; a busy machine may not
    for _ in range(5):
        port.poll()
    port.heartbeat()
    assert heard(gcs)
    assert not any(heard(s) for s in strangers)
    for s in [gcs, *strangers]:
        s.close()
    link.close()
