"""The plant's local tangent plane: local NED metres <-> latitude, longitude, altitude.

The plant flies in a local NED frame whose origin is on the ground (SPEC 2.2); a ground
station wants the vehicle on a map. The origin's geodetic position comes from the
scenario (``[mission] origin_lla``). The mapping is ArduPilot's and MAVProxy's flat
earth: a sphere of radius 6 378 100 m, longitude scaled by the cosine of the origin's
latitude. Over a lab's few hundred metres it differs from an ellipsoidal tangent plane
by millimetres, and it is exactly invertible, so a position sent and read back is the
same position.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

EARTH_RADIUS_M = 6_378_100.0  # ArduPilot's LATLON_TO_M sphere
Vec3 = tuple[float, float, float]


@dataclass(frozen=True)
class TangentPlane:
    """The local frame's origin: latitude and longitude (degrees), altitude AMSL (metres)."""

    lat_deg: float
    lon_deg: float
    alt_m: float

    @property
    def _east_scale(self) -> float:
        return math.cos(math.radians(self.lat_deg))

    def to_global(self, north_m: float, east_m: float, down_m: float) -> Vec3:
        """Local NED to (latitude deg, longitude deg, altitude AMSL m)."""
        lat = self.lat_deg + math.degrees(north_m / EARTH_RADIUS_M)
        lon = self.lon_deg + math.degrees(east_m / (EARTH_RADIUS_M * self._east_scale))
        return (lat, lon, self.alt_m - down_m)

    def to_local(self, lat_deg: float, lon_deg: float, alt_m: float) -> Vec3:
        """(latitude deg, longitude deg, altitude AMSL m) to local NED metres."""
        north = math.radians(lat_deg - self.lat_deg) * EARTH_RADIUS_M
        east = math.radians(lon_deg - self.lon_deg) * EARTH_RADIUS_M * self._east_scale
        return (north, east, self.alt_m - alt_m)
