"""UDP transport for the plant: bind (``udpin``), receive datagrams, reply to peers."""

from __future__ import annotations

import contextlib
import ipaddress
import os
import select
import socket
import time

from sitl.errors import ConfigError

MAX_DATAGRAM = 65535


def parse_listen_url(url: str) -> tuple[str, int]:
    """``udpin:HOST:PORT`` (or ``udp:``, as mavutil reads it) to ``(host, port)``."""
    scheme, _, rest = url.partition(":")
    host, _, port_text = rest.rpartition(":")
    if scheme not in ("udpin", "udp") or not host or not port_text.isdigit():
        raise ConfigError(f"--listen {url!r}: expected udpin:HOST:PORT, e.g. udpin:127.0.0.1:14560")
    port = int(port_text)
    if port > 65535:
        raise ConfigError(f"--listen {url!r}: port must be 0..65535")
    return host, port


def is_loopback(host: str) -> bool:
    """Whether ``host`` is this machine only (127.0.0.0/8, ::1, localhost)."""
    try:
        return ipaddress.ip_address(socket.gethostbyname(host)).is_loopback
    except (OSError, ValueError):
        return False


class UdpServer:
    """A bound, non-blocking UDP socket: :meth:`bind` one, or take an :meth:`inherited` one."""

    def __init__(self, sock: socket.socket) -> None:
        sock.setblocking(False)
        self.sock = sock

    @classmethod
    def bind(cls, host: str, port: int) -> UdpServer:
        """Bind ``host:port``; port 0 picks a free ephemeral port."""
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            sock.bind((host, port))
        except OSError as exc:
            sock.close()
            raise ConfigError(f"cannot bind udpin:{host}:{port} ({exc.strerror})") from None
        return cls(sock)

    @classmethod
    def inherited(cls, fd: int) -> UdpServer:
        """The bound UDP socket a parent passed as file descriptor ``fd`` (the parent knows
        its port before this process starts, so it can start the companion at once)."""
        try:
            sock = socket.socket(fileno=fd)
        except OSError as exc:
            raise ConfigError(f"--listen-fd {fd}: not an open socket ({exc.strerror})") from None
        except ValueError:  # a negative descriptor
            raise ConfigError(f"--listen-fd {fd}: not a file descriptor") from None
        if sock.family != socket.AF_INET or sock.type != socket.SOCK_DGRAM:
            sock.detach()
            raise ConfigError(f"--listen-fd {fd}: not an IPv4 UDP socket")
        if sock.getsockname()[1] == 0:
            sock.detach()
            raise ConfigError(f"--listen-fd {fd}: the socket is not bound")
        return cls(sock)

    @property
    def address(self) -> tuple[str, int]:
        host, port = self.sock.getsockname()
        return host, port

    def recv(
        self, timeout_s: float, wake: socket.socket | None = None, poll_s: float = 0.0
    ) -> list[tuple[bytes, tuple[str, int]]]:
        """Wait up to ``timeout_s`` for traffic (or for ``wake`` to become readable: a
        signal), then drain every queued datagram. With ``poll_s``, first poll the socket
        for up to that long, yielding the CPU to anything else that is runnable, and only
        then sleep: a process with a CPU of its own is then not woken for each datagram
        (on this kind of VM the wake-up costs as much as a lockstep step's work). The poll
        is part of the wait: it ends at ``timeout_s`` too, and on ``wake``."""
        watched = [self.sock] if wake is None else [self.sock, wake]
        end = time.monotonic() + max(timeout_s, 0.0)
        ready: list[socket.socket] = []
        if poll_s > 0.0:
            poll_end = min(time.monotonic() + poll_s, end)
            while not (ready := select.select(watched, [], [], 0.0)[0]):
                if time.monotonic() >= poll_end:
                    break
                os.sched_yield()
        if not ready:
            ready, _, _ = select.select(watched, [], [], max(end - time.monotonic(), 0.0))
        if wake is not None and wake in ready:  # read it empty: the next wait waits again
            with contextlib.suppress(BlockingIOError, InterruptedError):
                while wake.recv(64):
                    pass
        return self._drain() if self.sock in ready else []

    def _drain(self) -> list[tuple[bytes, tuple[str, int]]]:
        """Every datagram queued now (none: an empty list)."""
        out: list[tuple[bytes, tuple[str, int]]] = []
        while True:
            try:
                data, addr = self.sock.recvfrom(MAX_DATAGRAM)
            except (BlockingIOError, InterruptedError):
                return out
            except ConnectionRefusedError:  # ICMP from a peer that went away
                continue
            out.append((data, addr))

    def send(self, data: bytes, addr: tuple[str, int]) -> None:
        # UDP: a full buffer or a vanished peer loses this datagram, as the wire would.
        with contextlib.suppress(BlockingIOError, ConnectionRefusedError, InterruptedError):
            self.sock.sendto(data, addr)

    def close(self) -> None:
        self.sock.close()
