# Copyright 2026 The brightvo authors
#
# Licensed under the Apache License, Version 2.0 (the "License");
# you may not use this file except in compliance with the License.
# You may obtain a copy of the License at
#
#     http://www.apache.org/licenses/LICENSE-2.0
#
# Unless required by applicable law or agreed to in writing, software
# distributed under the License is distributed on an "AS IS" BASIS,
# WITHOUT WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied.
# See the License for the specific language governing permissions and
# limitations under the License.

"""WGS84 <-> local east-north-up (ENU) about an origin fix, through ECEF. SI units, degrees."""

import numpy as np

_A = 6378137.0  # WGS84 semi-major axis (m)
_E2 = 6.69437999014e-3  # first eccentricity squared


def ecef_from_wgs84(lat_deg, lon_deg, alt_m):
    lat, lon = np.radians(lat_deg), np.radians(lon_deg)
    n = _A / np.sqrt(1 - _E2 * np.sin(lat) ** 2)
    return np.array([(n + alt_m) * np.cos(lat) * np.cos(lon),
                     (n + alt_m) * np.cos(lat) * np.sin(lon),
                     (n * (1 - _E2) + alt_m) * np.sin(lat)])


def _enu_rotation(lat_deg, lon_deg):
    """Rows: the east, north and up unit vectors at the origin, in ECEF."""
    lat, lon = np.radians(lat_deg), np.radians(lon_deg)
    return np.array([[-np.sin(lon), np.cos(lon), 0.0],
                     [-np.sin(lat) * np.cos(lon), -np.sin(lat) * np.sin(lon), np.cos(lat)],
                     [np.cos(lat) * np.cos(lon), np.cos(lat) * np.sin(lon), np.sin(lat)]])


def enu_from_wgs84(lat_deg, lon_deg, alt_m, origin):
    """ENU position (m) of a fix relative to origin = (lat_deg, lon_deg, alt_m)."""
    delta = ecef_from_wgs84(lat_deg, lon_deg, alt_m) - ecef_from_wgs84(*origin)
    return _enu_rotation(origin[0], origin[1]) @ delta


def wgs84_from_enu(enu, origin):
    """Inverse of enu_from_wgs84 (Bowring's iteration; sub-millimetre near the origin)."""
    ecef = ecef_from_wgs84(*origin) + _enu_rotation(origin[0], origin[1]).T @ np.asarray(enu)
    x, y, z = ecef
    lon = np.arctan2(y, x)
    p = np.hypot(x, y)
    lat = np.arctan2(z, p * (1 - _E2))
    for _ in range(5):
        n = _A / np.sqrt(1 - _E2 * np.sin(lat) ** 2)
        alt = p / np.cos(lat) - n
        lat = np.arctan2(z, p * (1 - _E2 * n / (n + alt)))
    n = _A / np.sqrt(1 - _E2 * np.sin(lat) ** 2)
    return float(np.degrees(lat)), float(np.degrees(lon)), float(p / np.cos(lat) - n)


def yaw_alignment(source_xy, target_xy):
    """
    Return (yaw, t) minimising sum |R(yaw) s + t - d|^2 over 2-D point pairs.

    Both frames are gravity-aligned, so only the heading and the offset are unknown.
    """
    s, d = np.asarray(source_xy, float), np.asarray(target_xy, float)
    sc, dc = s - s.mean(axis=0), d - d.mean(axis=0)
    yaw = np.arctan2(np.sum(sc[:, 0] * dc[:, 1] - sc[:, 1] * dc[:, 0]),
                     np.sum(sc[:, 0] * dc[:, 0] + sc[:, 1] * dc[:, 1]))
    c, si = np.cos(yaw), np.sin(yaw)
    R = np.array([[c, -si], [si, c]])
    return float(yaw), d.mean(axis=0) - R @ s.mean(axis=0)
