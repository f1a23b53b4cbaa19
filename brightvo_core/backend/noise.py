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
Every noise model of the factor graph, built in one place with its physical meaning.

GTSAM tangent orders: Pose3 is [rotation (rad), translation (m)] in the body frame;
imuBias.ConstantBias is [accelerometer (m/s^2), gyroscope (rad/s)].
"""

import gtsam
import numpy as np


def prior_pose(backend, roll_pitch_sigma_rad):
    """First pose: fixes the odom origin and yaw; roll/pitch as well as gravity tells them."""
    return gtsam.noiseModel.Diagonal.Sigmas(np.array(
        [roll_pitch_sigma_rad, roll_pitch_sigma_rad, backend.prior_yaw_sigma_rad,
         *[backend.prior_position_sigma_m] * 3]))


def prior_velocity(sigma_m_s):
    return gtsam.noiseModel.Isotropic.Sigma(3, sigma_m_s)


def prior_bias(gyro_sigma_rad_s, accel_sigma_m_s2):
    return gtsam.noiseModel.Diagonal.Sigmas(np.array([accel_sigma_m_s2] * 3
                                                     + [gyro_sigma_rad_s] * 3))


def pose_from_covariance(cov_rot_trans, floor_sigma):
    """Build a Gaussian from a 6x6 [rot, trans] covariance, floored against overconfidence."""
    cov = 0.5 * (np.asarray(cov_rot_trans, float) + np.asarray(cov_rot_trans, float).T)
    return gtsam.noiseModel.Gaussian.Covariance(cov + np.eye(6) * floor_sigma ** 2)


def bias_walk(imu, dt_s):
    """Bias change over dt when no IMU factor carries it (IMU gap): the random walk's spread."""
    root_dt = np.sqrt(max(dt_s, 1e-3))
    return prior_bias(imu.gyro_bias_walk_rad_s2_sqrthz * root_dt,
                      imu.accel_bias_walk_m_s3_sqrthz * root_dt)


def still_velocity_sigma(backend, settled):
    """Standing still: zero velocity to within creep, much tighter once clearly parked."""
    return backend.settled_velocity_sigma_m_s if settled else backend.zero_velocity_sigma_m_s


def zero_velocity(backend, settled):
    return gtsam.noiseModel.Isotropic.Sigma(3, still_velocity_sigma(backend, settled))


def no_motion(backend, dt_s, settled):
    """Standing still: the pose does not change between keyframes (a tight between factor)."""
    return gtsam.noiseModel.Diagonal.Sigmas(np.array(
        [1e-4] * 3 + [still_velocity_sigma(backend, settled) * max(dt_s, 1e-3)] * 3))


def unconstrained_velocity():
    """Without IMU the velocity is not observed; a weak prior keeps the system solvable."""
    return gtsam.noiseModel.Isotropic.Sigma(3, 30.0)


def gnss_position(cov_enu_aligned, floor_sigma_m):
    """Weigh a GNSS fix by its own covariance (in the smoother frame), floored."""
    cov = 0.5 * (np.asarray(cov_enu_aligned, float) + np.asarray(cov_enu_aligned, float).T)
    return gtsam.noiseModel.Gaussian.Covariance(cov + np.eye(3) * floor_sigma_m ** 2)
