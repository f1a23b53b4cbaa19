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
SensorIntake: the checks every live message passes before it reaches the estimator.

ROS-free, so each bad input has a test here; the node calls it from its callbacks. A bad
message is skipped, counted by reason and warned about (the caller throttles the warnings);
nothing raises and the stream goes on.
"""

import collections

from brightvo_core.datasets.messages import (
    camera_info_from_msg,
    compressed_image_from_msg,
    gnss_from_msg,
    image_from_msg,
    imu_from_msg,
)
from brightvo_core.errors import BrightVOError

FUTURE_TOLERANCE_NS = 1_000_000_000
MISSING_WARN_FRACTION = 0.02


class StampGaps:
    """
    Images missing from a camera stream, told by gaps in its stamps.

    A gap of k nominal intervals (the median of the recent regular ones) is k - 1 missing
    images: a driver that skipped them, or a transport that lost them (best-effort DDS drops
    large raw images from a reliable publisher).
    """

    def __init__(self, history=50):
        self.received = 0
        self.missing = 0
        self._last_ns = None
        self._intervals = collections.deque(maxlen=history)

    def add(self, t_ns):
        last, self._last_ns = self._last_ns, t_ns
        self.received += 1
        if last is None or t_ns <= last:
            return  # the first image, or time went back (a bag loop): start over
        dt = t_ns - last
        nominal = (sorted(self._intervals)[len(self._intervals) // 2]
                   if len(self._intervals) >= 5 else None)
        if nominal and dt > 1.5 * nominal:
            self.missing += round(dt / nominal) - 1
        else:
            self._intervals.append(dt)  # only regular intervals teach the rate

    @property
    def missing_fraction(self):
        return self.missing / max(self.missing + self.received, 1)


class SensorIntake:
    """
    Decode and vet camera_info, image and IMU messages.

    ``now_ns``: the node's clock (simulated time when replaying); ``warn``: called with one
    line per problem.
    """

    def __init__(self, now_ns, warn, camera_info_timeout_s=5.0):
        self.now_ns = now_ns
        self.warn = warn
        self.camera_info_timeout_ns = int(camera_info_timeout_s * 1e9)
        self.intrinsics = None
        self.skipped = collections.Counter()
        self._first_waiting_ns = None  # when the first image without camera_info came
        self._waiting = None  # the newest image without camera_info: (msg, compressed)
        self._last_imu_ns = None
        self.gaps = StampGaps()

    def _skip(self, reason, detail=''):
        self.skipped[reason] += 1
        self.warn(f'skipped a message: {reason}{f" ({detail})" if detail else ""}')
        return None

    def camera_info(self, msg):
        """Keep the first valid CameraInfo; returns it (or None when this one is bad)."""
        if self.intrinsics is not None:
            return self.intrinsics
        try:
            self.intrinsics = camera_info_from_msg(msg)
        except BrightVOError as err:
            return self._skip('bad camera_info', err)
        return self.intrinsics

    def image(self, msg, compressed=False):
        """Return an ImageFrame fit for the estimator, or None (skipped and counted)."""
        if self.intrinsics is None:
            now = self.now_ns()
            self._first_waiting_ns = self._first_waiting_ns or now
            waited_ns = now - self._first_waiting_ns
            if waited_ns > self.camera_info_timeout_ns:
                self.warn(f'images for {waited_ns * 1e-9:.0f} s and no camera_info yet: they '
                          'are skipped until one comes')
            if self._waiting is not None:  # only the newest waits for camera_info
                self.skipped['image before camera_info'] += 1
            self._waiting = (msg, compressed)
            return None
        return self._vet_image(msg, compressed)

    def release_waiting(self):
        """
        Return the image that waited for camera_info, vetted, once camera_info came.

        A driver may publish the first image just before its camera_info; that image is not
        lost. None when nothing waits (or it fails its checks, counted as usual).
        """
        if self.intrinsics is None or self._waiting is None:
            return None
        msg, compressed = self._waiting
        self._waiting = None
        return self._vet_image(msg, compressed)

    def _vet_image(self, msg, compressed):
        try:
            frame = (compressed_image_from_msg if compressed else image_from_msg)(msg)
        except BrightVOError as err:
            return self._skip('bad image', err)
        size = (frame.width, frame.height)
        expected = (self.intrinsics.width, self.intrinsics.height)
        if size != expected:
            return self._skip('image size differs from camera_info',
                              f'{size[0]}x{size[1]}, camera_info {expected[0]}x{expected[1]}')
        if self._future(frame.t_ns):
            return self._skip('image stamp in the future')
        self.gaps.add(frame.t_ns)
        if self.gaps.received >= 20 and self.gaps.missing_fraction > MISSING_WARN_FRACTION:
            self.warn(f'{self.gaps.missing} of {self.gaps.missing + self.gaps.received} images '
                      'missing (gaps in their stamps): lost on the way? Large raw images from a '
                      'reliable publisher need a reliable subscription over DDS (qos_overrides.'
                      '<image topic>.subscription.reliability:=reliable)')
        return frame

    def imu(self, msg):
        """Return an ImuSample, or None (skipped and counted)."""
        try:
            sample = imu_from_msg(msg)
        except BrightVOError as err:
            return self._skip('bad imu', err)
        if self._future(sample.t_ns):
            return self._skip('imu stamp in the future')
        last = self._last_imu_ns
        if last is not None and sample.t_ns <= last - FUTURE_TOLERANCE_NS:
            # a clock jump (bag loop): passed on, the estimator resets on it
            self.warn(f'IMU stamps jumped back {(last - sample.t_ns) * 1e-9:.1f} s')
        elif last is not None and sample.t_ns <= last:
            self._last_imu_ns = max(last, sample.t_ns)
            return self._skip('imu stamp not after the previous one')
        self._last_imu_ns = sample.t_ns
        return sample

    def gnss(self, msg):
        """Return a GnssFix, or None (skipped and counted)."""
        try:
            fix = gnss_from_msg(msg)
        except BrightVOError as err:
            return self._skip('bad gnss', err)
        if self._future(fix.t_ns):
            return self._skip('gnss stamp in the future')
        return fix

    def _future(self, t_ns):
        now = self.now_ns()
        return now > 0 and t_ns > now + FUTURE_TOLERANCE_NS
