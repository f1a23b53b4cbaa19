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

"""GTSAM preintegration parameters from config (built here and nowhere else) and integration."""

import itertools

import gtsam
import numpy as np

# GTSAM adds this to its integration covariance to absorb the error of discrete integration.
_INTEGRATION_SIGMA = 1e-4


def preintegration_params(imu_config, T_body_imu):
    """
    Build the CombinedImuFactor parameters: z-up gravity, noise, bias walks, IMU mounting.

    GTSAM takes continuous-time covariances (density^2) and ``body_P_sensor`` = T_body_imu,
    so measurements stay in the IMU frame while the states are body poses.
    """
    params = gtsam.PreintegrationCombinedParams.MakeSharedU(imu_config.gravity_m_s2)
    params.setGyroscopeCovariance(np.eye(3) * imu_config.gyro_noise_rad_s_sqrthz ** 2)
    params.setAccelerometerCovariance(np.eye(3) * imu_config.accel_noise_m_s2_sqrthz ** 2)
    params.setBiasOmegaCovariance(np.eye(3) * imu_config.gyro_bias_walk_rad_s2_sqrthz ** 2)
    params.setBiasAccCovariance(np.eye(3) * imu_config.accel_bias_walk_m_s3_sqrthz ** 2)
    params.setIntegrationCovariance(np.eye(3) * _INTEGRATION_SIGMA ** 2)
    if not np.allclose(T_body_imu, np.eye(4)):
        params.setBodyPSensor(gtsam.Pose3(np.asarray(T_body_imu, float)))
    return params


def preintegrate(segment, params, bias):
    """
    Integrate an ImuSegment with the given bias estimate (a gtsam.imuBias.ConstantBias).

    Each interval uses the mean of its two end samples (trapezoidal), which halves the
    discretisation error of GTSAM's hold-the-first-sample model on curving, braking drives.
    """
    pim = gtsam.PreintegratedCombinedMeasurements(params, bias)
    samples = segment.samples
    for a, b in itertools.pairwise(samples):
        dt_s = (b.t_ns - a.t_ns) * 1e-9
        if dt_s > 0:
            pim.integrateMeasurement(0.5 * (a.accel_m_s2 + b.accel_m_s2),
                                     0.5 * (a.gyro_rad_s + b.gyro_rad_s), dt_s)
    return pim
