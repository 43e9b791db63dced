"""A UDP relay between companion and plant that records commands and can drop answers."""

from __future__ import annotations

import os
import select
import socket
import threading
from collections.abc import Callable

os.environ["MAVLINK20"] = "1"
from pymavlink.dialects.v20 import common as mavlink


class Relay:
    """Companion -> relay port -> plant, and back; ``drop(k)`` decides answer k's fate."""

    def __init__(self, plant_port: int, drop: Callable[[int], bool] = lambda k: False) -> None:
        self.front = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.front.bind(("127.0.0.1", 0))
        self.back = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.back.bind(("127.0.0.1", 0))
        self.plant = ("127.0.0.1", plant_port)
        self.port = self.front.getsockname()[1]
        self.drop = drop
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
            ready, _, _ = select.select([self.front, self.back], [], [], 0.1)
            for sock in ready:
                data, addr = sock.recvfrom(65535)
                if sock is self.front:
                    self._companion = addr
                    for m in self._codec.parse_buffer(data) or []:
                        if m.get_type() == "SERVO_OUTPUT_RAW":
                            self.commands.append(
                                (
                                    m.time_usec,
                                    (m.servo1_raw, m.servo2_raw, m.servo3_raw, m.servo4_raw),
                                )
                            )
                    self.back.sendto(data, self.plant)
                elif self._companion is not None:
                    k = self._answers
                    self._answers += 1
                    if self.drop(k):
                        self.dropped += 1
                        continue
                    self.front.sendto(data, self._companion)

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=5)
        self.front.close()
        self.back.close()
