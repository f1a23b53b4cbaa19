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

"""Every bad live input the node can meet: skipped, counted, warned about; the stream goes on."""

from brightvo_core.datasets.messages import MessageEncoder
from brightvo_core.datasets.rosbag import jazzy_typestore
from brightvo_core.intake import SensorIntake
from brightvo_core.types import CameraIntrinsics, ImageFrame, ImuSample
import numpy as np
import pytest

S = 1_000_000_000
INTRINSICS = CameraIntrinsics(8, 6, 10.0, 10.0, 4.0, 3.0, frame_id='cam')


class Clock:
    def __init__(self, t_ns=100 * S):
        self.t_ns = t_ns

    def __call__(self):
        return self.t_ns


@pytest.fixture
def enc():
    return MessageEncoder.for_typestore(jazzy_typestore())


@pytest.fixture
def intake(enc):
    warnings = []
    clock = Clock()
    intake = SensorIntake(clock, warnings.append, camera_info_timeout_s=5.0)
    intake.clock, intake.warnings = clock, warnings
    return intake


def image(enc, t_ns, shape=(6, 8)):
    return enc.image(ImageFrame(t_ns, np.zeros(shape, np.uint8), frame_id='cam'))


def imu(enc, t_ns, gyro=(0.0, 0.0, 0.0)):
    return enc.imu(ImuSample(t_ns, gyro, [0.0, 0.0, 9.81]))


def test_images_wait_for_camera_info_and_a_long_wait_is_warned(intake, enc):
    intake.clock.t_ns += 60 * S  # a camera that starts late is no camera_info problem
    assert intake.image(image(enc, 99 * S)) is None
    assert intake.warnings == []
    intake.clock.t_ns += 6 * S
    assert intake.image(image(enc, 100 * S)) is None
    assert intake.skipped['image before camera_info'] == 1  # the newest one waits
    assert 'images for 6 s and no camera_info yet' in intake.warnings[-1]
    assert intake.release_waiting() is None  # still no camera_info
    intake.camera_info(enc.camera_info(0, INTRINSICS))
    waited = intake.release_waiting()
    assert isinstance(waited, ImageFrame) and waited.t_ns == 100 * S
    assert intake.release_waiting() is None
    assert isinstance(intake.image(image(enc, 101 * S)), ImageFrame)


def test_unknown_encoding_and_step_mismatch_are_skipped(intake, enc):
    intake.camera_info(enc.camera_info(0, INTRINSICS))
    bad = image(enc, 99 * S)
    bad.encoding = 'yuv422'
    assert intake.image(bad) is None
    short = image(enc, 99 * S)
    short.step = 3
    assert intake.image(short) is None
    assert intake.skipped['bad image'] == 2
    assert 'yuv422' in intake.warnings[0] and 'step' in intake.warnings[1]
    assert intake.image(image(enc, 100 * S)) is not None  # the stream goes on


def test_an_image_of_another_size_mid_stream_is_skipped(intake, enc):
    intake.camera_info(enc.camera_info(0, INTRINSICS))
    assert intake.image(image(enc, 99 * S)) is not None
    assert intake.image(image(enc, 99 * S + 1, shape=(12, 16))) is None
    assert intake.skipped['image size differs from camera_info'] == 1
    assert '16x12, camera_info 8x6' in intake.warnings[-1]


def test_messages_from_the_future_are_skipped(intake, enc):
    intake.camera_info(enc.camera_info(0, INTRINSICS))
    assert intake.image(image(enc, 105 * S)) is None
    assert intake.imu(imu(enc, 105 * S)) is None
    assert intake.skipped['image stamp in the future'] == 1
    assert intake.skipped['imu stamp in the future'] == 1
    assert intake.image(image(enc, 100 * S + S // 2)) is not None  # within tolerance


def test_imu_with_nan_or_stamps_going_back_is_skipped(intake, enc):
    assert intake.imu(imu(enc, 99 * S)) is not None
    nan = imu(enc, 99 * S + 5)
    nan.angular_velocity.x = float('nan')
    assert intake.imu(nan) is None
    assert intake.imu(imu(enc, 99 * S - 1000)) is None  # behind the previous sample
    assert intake.imu(imu(enc, 99 * S)) is None  # a repeat
    assert intake.skipped['bad imu'] == 1
    assert intake.skipped['imu stamp not after the previous one'] == 2
    assert intake.imu(imu(enc, 99 * S + 5_000_000)) is not None


def test_a_bag_loop_passes_on_with_a_warning(intake, enc):
    assert intake.imu(imu(enc, 99 * S)) is not None
    assert intake.imu(imu(enc, 10 * S)) is not None  # 89 s back: the estimator resets
    assert 'jumped back' in intake.warnings[-1]


def test_bad_camera_info_waits_for_a_good_one(intake, enc):
    bad = enc.camera_info(0, INTRINSICS)
    bad.k = np.zeros(9)
    assert intake.camera_info(bad) is None
    assert intake.skipped['bad camera_info'] == 1
    assert intake.camera_info(enc.camera_info(0, INTRINSICS)) == INTRINSICS


def test_gnss_fixes_pass_and_bad_ones_are_skipped(intake, enc):
    from brightvo_core.types import GnssFix

    good = enc.navsatfix(GnssFix(99 * S, 48.1, 11.5, 520.0))
    assert intake.gnss(good).latitude_deg == 48.1
    good.latitude = float('nan')
    assert intake.gnss(good) is None
    assert intake.skipped['bad gnss'] == 1


def test_images_missing_from_the_stream_are_counted_and_warned(intake, enc):
    intake.camera_info(enc.camera_info(0, INTRINSICS))
    dt = S // 20
    stamps = [i * dt + (i % 3) * 1000 for i in range(100) if i % 4 != 3]  # every 4th lost
    for t in stamps:
        assert intake.image(image(enc, t)) is not None
    # 25 lost: the last is never seen missing, the first comes before the rate is known
    assert intake.gaps.received == 75 and intake.gaps.missing == 23
    assert any('images missing (gaps in their stamps)' in w and 'reliability:=reliable' in w
               for w in intake.warnings)


def test_a_regular_stream_and_a_bag_loop_miss_nothing(intake, enc):
    intake.camera_info(enc.camera_info(0, INTRINSICS))
    for t in [i * S // 10 for i in range(40)] + [i * S // 10 for i in range(40)]:
        intake.image(image(enc, t))
    assert intake.gaps.missing == 0 and not intake.warnings
