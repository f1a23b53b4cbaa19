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
SensorSync: the one ingest path from messages in arrival order to what the pipeline takes.

Camera and IMU arrive interleaved, not in time order: the IMU sample that closes a frame
interval often comes just after the image (EuRoC), an IMU may stamp on its own clock, and
drivers reorder briefly. The pipeline needs each image only once the IMU covers its stamp.
So images wait here until an IMU sample at or past their stamp has arrived, or, bounded,
until ``imu.max_wait_s`` of arrival time has passed (then they go on and are counted); IMU
samples pass at once, moved onto the camera clock by ``imu.time_offset_s`` (the pipeline's
IMU buffer sorts those that come out of order within ``imu.reorder_window_s``).
``brightvo run`` (arrival time = the bag's log time) and the node (arrival time = its clock)
both feed the pipeline through this class, so a bag gives the same trajectory either way.
"""

import bisect
import collections
import dataclasses

IMU, IMAGE, GNSS = 'imu', 'image', 'gnss'
_TIME_JUMP_NS = 1_000_000_000  # further back than this: the stream restarted (a bag loop)


class SensorSync:
    """
    ``add(kind, value, arrival_ns)`` and ``poll(arrival_ns)`` return (kind, value) releases.

    ``imu_expected``: True when the stream has an IMU (a bag with an IMU topic), False when it
    has none, None when unknown (live): then images wait only once an IMU sample was seen.
    """

    def __init__(self, imu_config, imu_expected=None):
        self.offset_ns = round(imu_config.time_offset_s * 1e9)
        self.max_wait_ns = round(imu_config.max_wait_s * 1e9)
        self.imu_expected = imu_expected
        self.counters = collections.Counter()
        self._images = []  # (t_ns, arrival_ns, seq, frame), sorted by stamp
        self._seq = 0
        self._newest_imu_ns = None
        self._released_ns = None  # stamp of the last image released

    def add(self, kind, value, arrival_ns):
        """Take one message; returns what is ready, in the order the pipeline wants it."""
        if kind == IMU:
            return self._add_imu(value, arrival_ns)
        if kind == IMAGE:
            return self._add_image(value, arrival_ns)
        return [(kind, value)] + self.poll(arrival_ns)

    def poll(self, arrival_ns):
        """Release the images whose wait is over (time passes without messages, live)."""
        released = []
        while self._images:
            t_ns, arrived_ns, _, frame = self._images[0]
            covered = self._covered(t_ns)
            if not covered and arrival_ns - arrived_ns < self.max_wait_ns:
                break
            if not covered and self._waits_for_imu():
                self.counters['images without IMU (waited too long)'] += 1
            self._images.pop(0)
            self._released_ns = t_ns
            released.append((IMAGE, frame))
        return released

    def flush(self):
        """Release every image still waiting (end of a bag)."""
        return self.poll(float('inf'))

    @property
    def waiting(self):
        return len(self._images)

    def _waits_for_imu(self):
        if self.imu_expected is None:
            return self._newest_imu_ns is not None
        return self.imu_expected

    def _covered(self, t_ns):
        if not self._waits_for_imu():
            return True
        return self._newest_imu_ns is not None and self._newest_imu_ns >= t_ns

    def camera_clock(self, sample):
        """Return an IMU sample with its stamp on the camera's clock."""
        if not self.offset_ns:
            return sample
        return dataclasses.replace(sample, t_ns=sample.t_ns - self.offset_ns)

    def _add_imu(self, sample, arrival_ns):
        sample = self.camera_clock(sample)
        newest = self._newest_imu_ns
        if newest is not None and sample.t_ns < newest - _TIME_JUMP_NS:
            newest = None  # the clock went back (bag loop): coverage starts over
        self._newest_imu_ns = sample.t_ns if newest is None else max(newest, sample.t_ns)
        # the sample first: the pipeline interpolates each image's IMU up to its stamp from
        # the sample at or after it
        return [(IMU, sample)] + self.poll(arrival_ns)

    def _add_image(self, frame, arrival_ns):
        released = []
        newest = self._images[-1][0] if self._images else self._released_ns
        if newest is not None and frame.t_ns < newest - _TIME_JUMP_NS:
            released = self.flush()  # the stream restarted: what waited belongs before it
            self._released_ns = None
            imu = self._newest_imu_ns
            if imu is not None and imu > frame.t_ns + _TIME_JUMP_NS:
                self._newest_imu_ns = None  # that IMU was the old stream's
        elif self._released_ns is not None and frame.t_ns <= self._released_ns:
            self.counters['images out of order (dropped)'] += 1
            return self.poll(arrival_ns)
        self._seq += 1
        bisect.insort(self._images, (frame.t_ns, arrival_ns, self._seq, frame),
                      key=lambda item: item[:3])
        return released + self.poll(arrival_ns)
