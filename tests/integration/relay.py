"""A UDP relay between companion and plant: records commands, and impairs the link.

``drop(k)`` decides the fate of the plant's k-th answer (a deterministic loss pattern);
an :class:`Impairment` drops, duplicates and delays datagrams both ways at random from a
seed (independent delays reorder them), as a lossy radio link would.
"""

from __future__ import annotations

import heapq
import os
import random
import select
import socket
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

os.environ["MAVLINK20"] = "1"
from pymavlink.dialects.v20 import common as mavlink


@dataclass(frozen=True)
class Impairment:
    loss: float = 0.0  # probability that a datagram is lost, each way
    duplicate: float = 0.0  # probability that it arrives twice
    jitter_s: float = 0.0  # each copy is delayed uniformly in [0, jitter_s]
    seed: int = 1


class Relay:
    """Companion -> relay port -> plant, and back."""

    def __init__(
        self,
        plant_port: int,
        drop: Callable[[int], bool] = lambda k: False,
        impairment: Impairment | None = None,
    ) -> None:
        self.front = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.front.bind(("127.0.0.1", 0))
        self.back = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.back.bind(("127.0.0.1", 0))
        self.plant = ("127.0.0.1", plant_port)
        self.port = self.front.getsockname()[1]
        self.drop = drop
        self.impairment = impairment or Impairment()
        self._rng = random.Random(self.impairment.seed)
        self._queue: list[tuple[float, int, socket.socket, bytes, tuple[str, int]]] = []
        self._n = 0
        self.commands: list[tuple[int, tuple[int, int, int, int]]] = []
        self.dropped = 0
        self._answers = 0
        self._companion: tuple[str, int] | None = None
        self._codec = mavlink.MAVLink(None)
        self._codec.robust_parsing = True
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._loop, daemon=True)
        self._thread.start()

    def _loop(self) -> None:
        while not self._stop.is_set():
            wait = 0.1 if not self._queue else max(self._queue[0][0] - time.monotonic(), 0.0)
            ready, _, _ = select.select([self.front, self.back], [], [], min(wait, 0.1))
            for sock in ready:
                data, addr = sock.recvfrom(65535)
                if sock is self.front:
                    self._companion = addr
                    self._record(data)
                    self._impair(self.back, data, self.plant)
                elif self._companion is not None:
                    k = self._answers
                    self._answers += 1
                    if self.drop(k):
                        self.dropped += 1
                        continue
                    self._impair(self.front, data, self._companion)
            now = time.monotonic()
            while self._queue and self._queue[0][0] <= now:
                _, _, out, data, to = heapq.heappop(self._queue)
                out.sendto(data, to)

    def _impair(self, out: socket.socket, data: bytes, to: tuple[str, int]) -> None:
        imp, rng = self.impairment, self._rng
        if imp.loss and rng.random() < imp.loss:
            self.dropped += 1
            return
        copies = 2 if imp.duplicate and rng.random() < imp.duplicate else 1
        for _ in range(copies):
            if not imp.jitter_s:
                out.sendto(data, to)
                continue
            self._n += 1
            due = time.monotonic() + rng.uniform(0.0, imp.jitter_s)
            heapq.heappush(self._queue, (due, self._n, out, data, to))

    def _record(self, data: bytes) -> None:
        for m in self._codec.parse_buffer(data) or []:
            if m.get_type() == "SERVO_OUTPUT_RAW":
                pwm = (m.servo1_raw, m.servo2_raw, m.servo3_raw, m.servo4_raw)
                self.commands.append((m.time_usec, pwm))

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=5)
        self.front.close()
        self.back.close()
