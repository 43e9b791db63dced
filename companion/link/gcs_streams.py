"""What the ground-station port sends on its own, and how often (SPEC 4).

Each streamed message has an interval in milliseconds of simulation time (0: off), from
a default table; ``REQUEST_DATA_STREAM`` sets a whole group (ArduPilot's grouping of the
same messages), ``MAV_CMD_SET_MESSAGE_INTERVAL`` one message. Nothing goes faster than
the plant's telemetry, one state per control period.
"""

from __future__ import annotations

from companion.link.codec import mavlink

M = mavlink
DEFAULT_INTERVAL_MS = {
    M.MAVLINK_MSG_ID_ATTITUDE: 20,
    M.MAVLINK_MSG_ID_LOCAL_POSITION_NED: 20,
    M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: 100,
    M.MAVLINK_MSG_ID_POSITION_TARGET_LOCAL_NED: 20,
    M.MAVLINK_MSG_ID_NAMED_VALUE_FLOAT: 20,  # the FDD's W_HAT1..4
    M.MAVLINK_MSG_ID_SYS_STATUS: 1000,
    M.MAVLINK_MSG_ID_MISSION_CURRENT: 1000,
    M.MAVLINK_MSG_ID_HOME_POSITION: 1000,
    M.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN: 1000,
}
GROUPS = {  # REQUEST_DATA_STREAM's stream id -> its messages (MAV_DATA_STREAM_ALL: all but home)
    M.MAV_DATA_STREAM_EXTENDED_STATUS: (
        M.MAVLINK_MSG_ID_SYS_STATUS,
        M.MAVLINK_MSG_ID_MISSION_CURRENT,
        M.MAVLINK_MSG_ID_POSITION_TARGET_LOCAL_NED,
    ),
    M.MAV_DATA_STREAM_POSITION: (
        M.MAVLINK_MSG_ID_LOCAL_POSITION_NED,
        M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT,
    ),
    M.MAV_DATA_STREAM_EXTRA1: (M.MAVLINK_MSG_ID_ATTITUDE,),
    M.MAV_DATA_STREAM_EXTRA3: (M.MAVLINK_MSG_ID_NAMED_VALUE_FLOAT,),
}
GROUPS[M.MAV_DATA_STREAM_ALL] = tuple(m for g in GROUPS.values() for m in g)


class Streams:
    def __init__(self, period_ms: int) -> None:
        self.period_ms = period_ms
        self.interval_ms = dict(DEFAULT_INTERVAL_MS)
        self._next_ms = dict.fromkeys(self.interval_ms, 0)

    def due(self, t_ms: int) -> list[int]:
        """The messages to send at ``t_ms``."""
        out = []
        for msg_id, interval in self.interval_ms.items():
            if interval > 0 and t_ms >= self._next_ms[msg_id]:
                out.append(msg_id)
                # on the interval's grid: the same frames at the same times in every run
                self._next_ms[msg_id] = (t_ms // interval + 1) * interval
        return out

    def request_stream(self, stream_id: int, rate_hz: int, start: bool) -> bool:
        """REQUEST_DATA_STREAM; False for a stream id this port does not have."""
        group = GROUPS.get(stream_id)
        if group is None:
            return False
        for msg_id in group:
            self._set(msg_id, round(1000 / rate_hz) if start and rate_hz > 0 else 0)
        return True

    def set_interval(self, msg_id: int, interval_us: float) -> bool:
        """MAV_CMD_SET_MESSAGE_INTERVAL: -1 off, 0 the default, else the interval; False
        for a message this port does not stream."""
        if msg_id not in self.interval_ms:
            return False
        if interval_us < 0:
            self._set(msg_id, 0)
        elif interval_us == 0:
            self._set(msg_id, DEFAULT_INTERVAL_MS[msg_id])
        else:
            self._set(msg_id, round(interval_us / 1000))
        return True

    def _set(self, msg_id: int, interval_ms: int) -> None:
        # never faster than the telemetry, and on its grid
        if interval_ms > 0:
            interval_ms = max(self.period_ms, interval_ms // self.period_ms * self.period_ms)
        self.interval_ms[msg_id] = interval_ms
