"""Transport behind one small interface: ``send(bytes)`` and ``recv(timeout) -> [bytes]``.

``UdpClientLink`` connects to a bound peer and sends first (``udpout``, the plant);
``UdpServerLink`` binds and answers whoever talks to it (``udpin``, a ground station
that connects to us).
"""

from __future__ import annotations

import collections
import contextlib
import ipaddress
import os
import select
import socket
import time
from typing import Protocol

from companion.errors import ConfigError

MAX_DATAGRAM = 65535
PEER_LIMIT = 8


Address = tuple[str, int]


class Link(Protocol):
    def send(self, data: bytes) -> None: ...

    def recv(self, timeout_s: float) -> list[bytes]: ...

    def close(self) -> None: ...


class PeerLink(Link, Protocol):
    """A link that tells where each datagram came from, and sends only to the sources it
    was told to admit (the ground-station port: peers that sent a frame it accepted)."""

    def recv_from(self, timeout_s: float) -> list[tuple[bytes, Address]]: ...

    def admit(self, addr: Address) -> None: ...

    @property
    def has_peer(self) -> bool:
        """Whether a send reaches anyone (a port nobody has spoken to yet: no)."""
        ...


def is_loopback(host: str) -> bool:
    """Whether ``host`` is this machine only (127.0.0.0/8, ::1, localhost)."""
    try:
        return ipaddress.ip_address(socket.gethostbyname(host)).is_loopback
    except (OSError, ValueError):
        return False


def parse_url(url: str) -> tuple[str, str, int]:
    """``udpin:HOST:PORT`` / ``udpout:HOST:PORT`` (``udp:`` = udpin, as mavutil reads it)."""
    scheme, _, rest = url.partition(":")
    host, _, port_text = rest.rpartition(":")
    if scheme not in ("udpin", "udpout", "udp") or not host or not port_text.isdigit():
        raise ConfigError(f"{url!r}: expected udpin:HOST:PORT or udpout:HOST:PORT")
    port = int(port_text)
    if port > 65535 or (scheme == "udpout" and port == 0):
        raise ConfigError(f"{url!r}: bad port {port}")
    return ("udpin" if scheme == "udp" else scheme), host, port


def open_link(url: str, poll_s: float = 0.0) -> UdpClientLink | UdpServerLink:
    """The link of ``url``; ``poll_s``: how long a wait for traffic polls before it sleeps."""
    scheme, host, port = parse_url(url)
    link = UdpClientLink(host, port) if scheme == "udpout" else UdpServerLink(host, port)
    link.poll_s = poll_s
    return link


class _Udp:
    def __init__(self) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.setblocking(False)
        # A wait for traffic first polls the socket this long, yielding the CPU to anything
        # else runnable, and only then sleeps: a process with a CPU of its own is then not
        # woken for each datagram (on this kind of VM the wake-up costs as much as a
        # lockstep step's work; docs/BENCHMARKS.md, issue 13's thirteenth session).
        self.poll_s = 0.0

    def _drain(self, timeout_s: float) -> list[tuple[bytes, tuple[str, int]]]:
        """Wait up to ``timeout_s`` for traffic (polling first, within it), then every
        datagram queued."""
        end = time.monotonic() + max(timeout_s, 0.0)
        if self.poll_s > 0.0:
            poll_end = min(time.monotonic() + self.poll_s, end)
            while not (out := self._queued()) and time.monotonic() < poll_end:
                os.sched_yield()
            if out:
                return out
        ready, _, _ = select.select([self.sock], [], [], max(end - time.monotonic(), 0.0))
        return self._queued() if ready else []

    def _queued(self) -> list[tuple[bytes, tuple[str, int]]]:
        out: list[tuple[bytes, tuple[str, int]]] = []
        while True:
            try:
                out.append(self.sock.recvfrom(MAX_DATAGRAM))
            except (BlockingIOError, InterruptedError):
                return out
            except ConnectionRefusedError:  # ICMP from a peer that is gone
                continue

    def _sendto(self, data: bytes, addr: tuple[str, int]) -> None:
        with contextlib.suppress(BlockingIOError, ConnectionRefusedError, InterruptedError):
            self.sock.sendto(data, addr)

    def close(self) -> None:
        self.sock.close()


class UdpClientLink(_Udp):
    """Sends to a fixed peer from an ephemeral local port; accepts only that peer's datagrams."""

    def __init__(self, host: str, port: int) -> None:
        super().__init__()
        self.peer = (host, port)
        self.sock.bind(("127.0.0.1" if host in ("127.0.0.1", "localhost") else "0.0.0.0", 0))

    def send(self, data: bytes) -> None:
        self._sendto(data, self.peer)

    def recv(self, timeout_s: float) -> list[bytes]:
        return [d for d, a in self._drain(timeout_s) if a == self.peer]

    def recv_from(self, timeout_s: float) -> list[tuple[bytes, Address]]:
        return [(d, a) for d, a in self._drain(timeout_s) if a == self.peer]

    def admit(self, addr: Address) -> None:
        """The peer is fixed."""

    @property
    def has_peer(self) -> bool:
        return True


class UdpServerLink(_Udp):
    """Bound socket; sends to every peer heard from (at most :data:`PEER_LIMIT`)."""

    def __init__(self, host: str, port: int) -> None:
        super().__init__()
        try:
            self.sock.bind((host, port))
        except OSError as exc:
            self.sock.close()
            raise ConfigError(f"cannot bind udpin:{host}:{port} ({exc.strerror})") from None
        self.peers: collections.OrderedDict[tuple[str, int], None] = collections.OrderedDict()

    @property
    def address(self) -> tuple[str, int]:
        host, port = self.sock.getsockname()
        return host, port

    def send(self, data: bytes) -> None:
        for addr in self.peers:
            self._sendto(data, addr)

    def recv(self, timeout_s: float) -> list[bytes]:
        """Every datagram; each source becomes a peer."""
        out = []
        for data, addr in self._drain(timeout_s):
            self.admit(addr)
            out.append(data)
        return out

    def recv_from(self, timeout_s: float) -> list[tuple[bytes, Address]]:
        """Every datagram with its source; a source becomes a peer only once admitted."""
        return self._drain(timeout_s)

    @property
    def has_peer(self) -> bool:
        return bool(self.peers)

    def admit(self, addr: Address) -> None:
        """Send to ``addr`` from now on (the least recently heard of ``PEER_LIMIT`` goes)."""
        self.peers[addr] = None
        self.peers.move_to_end(addr)
        while len(self.peers) > PEER_LIMIT:
            self.peers.popitem(last=False)
