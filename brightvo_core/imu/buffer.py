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
A time-ordered IMU buffer that tolerates real drivers and bags.

Samples may arrive slightly out of order (within the reorder window); exact duplicates are
dropped; out-of-range readings are rejected. Everything dropped is counted by reason and
logged once per reason, never raised: one bad sample must not stop the estimator.
"""

import bisect
import collections
from dataclasses import dataclass
import logging

from brightvo_core.geometry import so3_exp
from brightvo_core.types import ImuSample
import numpy as np

LOG = logging.getLogger(__name__)
_TIME_JUMP_NS = 1_000_000_000


@dataclass(frozen=True)
class ImuSegment:
    """The IMU samples spanning [t0_ns, t1_ns], with samples interpolated exactly at both ends."""

    t0_ns: int
    t1_ns: int
    samples: tuple

    @property
    def max_gap_ns(self):
        stamps = [s.t_ns for s in self.samples]
        return int(np.max(np.diff(stamps))) if len(stamps) > 1 else 0

    def rotation(self):
        """
        R_imu0_imu1: the gyro's rotation over the segment (midpoint rule, bias not removed).

        For predictions where a bias of a few 0.01 rad/s does not matter (a frame's KLT
        guess: 0.003 rad over 0.1 s at 0.03 rad/s); the smoother's preintegration is what
        estimates motion.
        """
        R = np.eye(3)
        for a, b in zip(self.samples[:-1], self.samples[1:], strict=True):
            R = R @ so3_exp(0.5 * (a.gyro_rad_s + b.gyro_rad_s) * ((b.t_ns - a.t_ns) * 1e-9))
        return R


def interpolate(a, b, t_ns):
    """Linear interpolation between two samples at t_ns (a.t_ns <= t_ns <= b.t_ns)."""
    if b.t_ns == a.t_ns:
        return ImuSample(t_ns, a.gyro_rad_s, a.accel_m_s2, a.frame_id)
    w = (t_ns - a.t_ns) / (b.t_ns - a.t_ns)
    return ImuSample(int(t_ns), (1 - w) * a.gyro_rad_s + w * b.gyro_rad_s,
                     (1 - w) * a.accel_m_s2 + w * b.accel_m_s2, a.frame_id)


class ImuBuffer:
    """Sorted IMU samples with counters of what was dropped and why (``counts``)."""

    def __init__(self, imu_config, max_age_s=30.0):
        self.config = imu_config
        self.max_age_ns = int(max_age_s * 1e9)
        self._stamps = []
        self._samples = []
        self.counts = collections.Counter()

    def __len__(self):
        return len(self._samples)

    @property
    def newest_ns(self):
        return self._stamps[-1] if self._stamps else None

    @property
    def oldest_ns(self):
        return self._stamps[0] if self._stamps else None

    def clear(self):
        self._stamps.clear()
        self._samples.clear()

    def _drop(self, reason, sample):
        self.counts[reason] += 1
        if self.counts[reason] == 1:
            LOG.warning('IMU sample at %d ns dropped: %s (further drops are only counted)',
                        sample.t_ns, reason)
        return False

    def add(self, sample):
        """Insert a sample; returns False (and counts the reason) when it is dropped."""
        self.counts['received'] += 1
        if (np.abs(sample.gyro_rad_s).max() > self.config.max_gyro_rad_s
                or np.abs(sample.accel_m_s2).max() > self.config.max_accel_m_s2):
            return self._drop('out of sensor range', sample)
        newest = self.newest_ns
        if newest is not None and sample.t_ns < newest - _TIME_JUMP_NS:
            # far behind, not slightly late: the clock jumped back (a bag loops); start over
            LOG.warning('IMU time jumped back %.1f s: buffer cleared',
                        (newest - sample.t_ns) * 1e-9)
            self.counts['time jumps back'] += 1
            self.clear()
            newest = None
        if newest is not None and sample.t_ns < newest - self.config.reorder_window_s * 1e9:
            return self._drop('older than the reorder window', sample)
        i = bisect.bisect_left(self._stamps, sample.t_ns)
        if i < len(self._stamps) and self._stamps[i] == sample.t_ns:
            return self._drop('duplicate timestamp', sample)
        self._stamps.insert(i, sample.t_ns)
        self._samples.insert(i, sample)
        self._trim()
        return True

    def _trim(self):
        cutoff = self._stamps[-1] - self.max_age_ns
        k = bisect.bisect_left(self._stamps, cutoff)
        if k > 1:
            del self._stamps[:k - 1]
            del self._samples[:k - 1]

    def discard_before(self, t_ns):
        """Forget samples before t_ns, keeping the one just before it for interpolation."""
        k = bisect.bisect_right(self._stamps, t_ns) - 1
        if k > 0:
            del self._stamps[:k]
            del self._samples[:k]

    def covers(self, t0_ns, t1_ns):
        """Tell whether samples exist at or before t0_ns and at or after t1_ns."""
        return bool(self._stamps) and self._stamps[0] <= t0_ns and self._stamps[-1] >= t1_ns

    def between(self, t0_ns, t1_ns):
        """Return the ImuSegment over [t0_ns, t1_ns], or None where the buffer lacks it."""
        if t1_ns <= t0_ns or not self.covers(t0_ns, t1_ns):
            return None
        lo = bisect.bisect_right(self._stamps, t0_ns) - 1  # last sample at or before t0
        hi = bisect.bisect_left(self._stamps, t1_ns)  # first sample at or after t1
        inner = self._samples[lo + 1:hi]
        start = interpolate(self._samples[lo], self._samples[min(lo + 1, hi)], t0_ns)
        end = interpolate(self._samples[max(hi - 1, lo)], self._samples[hi], t1_ns)
        return ImuSegment(t0_ns, t1_ns, (start, *[s for s in inner if t0_ns < s.t_ns < t1_ns],
                                         end))

    def window(self, t0_ns, t1_ns):
        """Return the raw samples with t0_ns <= t <= t1_ns (for initialisation statistics)."""
        lo = bisect.bisect_left(self._stamps, t0_ns)
        hi = bisect.bisect_right(self._stamps, t1_ns)
        return self._samples[lo:hi]
