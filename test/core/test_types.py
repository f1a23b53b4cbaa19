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

from brightvo_core.errors import GeometryError
from brightvo_core.types import EstimatorStatus, ImageFrame, ImuSample, RelativePose, StateEstimate
import numpy as np
import pytest


def test_values_are_copied_and_read_only():
    gyro = np.array([0.1, 0.2, 0.3])
    sample = ImuSample(5, gyro, [0.0, 0.0, 9.81])
    gyro[0] = 99.0
    assert sample.gyro_rad_s[0] == 0.1  # the input was copied, never shared
    with pytest.raises(ValueError):
        sample.gyro_rad_s[0] = 1.0


def test_time_must_be_integer_nanoseconds():
    with pytest.raises(TypeError, match='nanoseconds'):
        ImuSample(1.5, [0, 0, 0], [0, 0, 0])


def test_nan_is_rejected_with_the_field_name():
    with pytest.raises(ValueError, match='accel_m_s2'):
        ImuSample(1, [0, 0, 0], [0, np.nan, 0])


def test_image_frame_checks_encoding_against_shape():
    ImageFrame(0, np.zeros((4, 5), np.uint8))
    ImageFrame(0, np.zeros((4, 5, 3), np.uint8), 'rgb8')
    with pytest.raises(ValueError, match='rgb8'):
        ImageFrame(0, np.zeros((4, 5), np.uint8), 'rgb8')
    with pytest.raises(ValueError, match='encoding'):
        ImageFrame(0, np.zeros((4, 5), np.uint8), 'yuv422')


def test_relative_pose_rejects_non_rigid_transform():
    with pytest.raises(GeometryError):
        RelativePose(0, 1, np.ones((4, 4)), np.eye(6))


def test_state_estimate_defaults():
    state = StateEstimate(10, np.eye(4), np.zeros(3), np.eye(6))
    assert state.status is EstimatorStatus.TRACKING
    assert state.twist_covariance_ros is None
    assert state.gyro_bias_rad_s.tolist() == [0.0, 0.0, 0.0]
