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

"""
GNSS fixes as position measurements in the smoother's frame.

Fixes become local ENU coordinates about the first fix. The smoother's frame is gravity-aligned
like ENU but its heading is arbitrary (zero at the start), so the two are tied by a heading and
an offset fitted (2-D Umeyama) on (estimated antenna position, fix) pairs once the vehicle has
driven far enough for the heading to be determined; from then on each fix matched to a
keyframe goes into the graph as a GPSFactorArm. A reset of the smoother starts the fit again.
"""

import collections

from brightvo_core.geodesy import enu_from_wgs84, yaw_alignment
import numpy as np

_PENDING = 50
_MIN_PAIRS = 5


class GnssAligner:
    """Match fixes to keyframes, fit the ENU -> smoother frame alignment, convert fixes."""

    def __init__(self, backend, lever_arm_m):
        self.backend = backend
        self.lever = np.asarray(lever_arm_m, float)
        self.origin = None
        self.counters = collections.Counter()
        self._pending = collections.deque(maxlen=_PENDING)
        self.reset()

    def reset(self):
        """Forget the alignment (the smoother's frame changed); the ENU origin stays."""
        self._pairs = []
        self._waiting = []
        self._R = None
        self._t = None

    @property
    def aligned(self):
        return self._R is not None

    def add(self, fix):
        """Take a NavSatFix-like GnssFix; fixes without a position fix are counted only."""
        if not fix.has_fix:
            self.counters['gnss without fix'] += 1
            return
        if self.origin is None:
            self.origin = (fix.latitude_deg, fix.longitude_deg, fix.altitude_m)
        enu = enu_from_wgs84(fix.latitude_deg, fix.longitude_deg, fix.altitude_m, self.origin)
        self._pending.append((fix.t_ns, enu, fix.position_covariance_enu))
        self.counters['gnss fixes'] += 1

    def measurements(self, index, t_ns, last):
        """
        Return the GPS measurements to add with keyframe ``index`` at t_ns.

        ``last`` is the smoother's keyframe before it. Fixes stamped up to a little after
        t_ns go to the nearer of the two keyframes (fixes often arrive after the image they
        belong to). Each is (keyframe index, antenna position, covariance) in the smoother
        frame; the list stays empty until the alignment is fitted, matched fixes feeding it.
        """
        tolerance = self.backend.gnss_max_time_offset_s * 1e9
        out = []
        while self._pending and self._pending[0][0] <= t_ns + tolerance:
            t_fix, enu, cov = self._pending.popleft()
            j, t_j = min(((last.index, last.t_ns), (index, t_ns)),
                         key=lambda kf: abs(kf[1] - t_fix))
            if abs(t_j - t_fix) > tolerance:
                self.counters['gnss fixes between keyframes'] += 1
                continue
            if not self.aligned:
                if j == last.index:
                    self._pair(last.nav.pose().matrix(), enu)
                else:
                    self._waiting.append(enu)
                continue
            velocity = last.nav.velocity()
            position = self._R @ enu + self._t + velocity * (t_j - t_fix) * 1e-9
            out.append((j, position, self._R @ cov @ self._R.T))
            self.counters['gnss factors'] += 1
        return out

    def observe(self, state):
        """After keyframe ``state`` is estimated: pair it with the fixes that waited for it."""
        for enu in self._waiting:
            self._pair(state.T_world_body, enu)
        self._waiting = []

    def _pair(self, T_world_body, enu):
        if self.aligned:
            return
        antenna = T_world_body[:3, :3] @ self.lever + T_world_body[:3, 3]
        self._pairs.append((antenna, enu))
        estimated = np.array([p[0] for p in self._pairs])
        if (len(self._pairs) >= _MIN_PAIRS and np.linalg.norm(np.ptp(estimated[:, :2], axis=0))
                >= self.backend.gnss_align_distance_m):
            self._fit()

    def _fit(self):
        estimated = np.array([p[0] for p in self._pairs])
        enu = np.array([p[1] for p in self._pairs])
        yaw, t_xy = yaw_alignment(enu[:, :2], estimated[:, :2])
        c, s = np.cos(yaw), np.sin(yaw)
        self._R = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        self._t = np.array([*t_xy, np.mean(estimated[:, 2] - enu[:, 2])])
        self.counters['gnss alignments'] += 1
