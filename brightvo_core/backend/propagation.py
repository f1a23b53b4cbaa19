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
IMU-rate propagation from the newest keyframe, for a high-rate odometry topic.

Runs beside the smoother (its own preintegration, on the IMU callback's thread): each new IMU
sample extends the preintegration from the last keyframe the smoother finished, and the
prediction becomes a StateEstimate stamped with the sample. When the smoother finishes a newer
keyframe, propagation restarts from it.
"""

import threading

from brightvo_core.geometry import (
    covariance_gtsam_to_ros,
    invert_transform,
    pose_covariance_body_to_world,
)
from brightvo_core.types import EstimatorStatus, StateEstimate
import gtsam
import numpy as np


class ImuPropagator:
    """``restart(keyframe, T_odom_body)`` after each smoother update; ``add(sample)`` per IMU."""

    def __init__(self, pim_params):
        self.params = pim_params
        self._lock = threading.Lock()
        self._keyframe = None
        self._T_odom_body = None
        self._pim = None
        self._previous = None

    def restart(self, keyframe, T_odom_body):
        with self._lock:
            self._keyframe = keyframe
            self._T_odom_body = np.array(T_odom_body)
            self._pim = gtsam.PreintegratedCombinedMeasurements(self.params, keyframe.bias)
            self._previous = None

    def suspend(self):
        """Stop until the next restart(): samples are being skipped, the chain is broken."""
        with self._lock:
            self._keyframe = None

    def add(self, sample):
        """Integrate one sample; returns the propagated StateEstimate (None before a keyframe)."""
        with self._lock:
            keyframe = self._keyframe
            if keyframe is None or sample.t_ns <= keyframe.t_ns:
                return None
            previous = self._previous
            start_ns = keyframe.t_ns if previous is None else previous.t_ns
            if sample.t_ns <= start_ns:
                return None
            # hold the first sample back to the keyframe, then trapezoids as the smoother does
            gyro = sample.gyro_rad_s if previous is None else 0.5 * (
                previous.gyro_rad_s + sample.gyro_rad_s)
            accel = sample.accel_m_s2 if previous is None else 0.5 * (
                previous.accel_m_s2 + sample.accel_m_s2)
            self._pim.integrateMeasurement(accel, gyro, (sample.t_ns - start_ns) * 1e-9)
            self._previous = sample
            nav = self._pim.predict(keyframe.nav, keyframe.bias)
            T = nav.pose().matrix()
            cov = keyframe.pose_covariance + self._pim.preintMeasCov()[:6, :6]
            T_odom = self._T_odom_body @ invert_transform(keyframe.nav.pose().matrix()) @ T
        return StateEstimate(sample.t_ns, T, nav.velocity(), covariance_gtsam_to_ros(
            pose_covariance_body_to_world(T[:3, :3], cov)), keyframe.bias.gyroscope(),
            keyframe.bias.accelerometer(), EstimatorStatus.TRACKING, T_odom_body=T_odom)
