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
The first state: attitude from gravity, gyro bias from a still start, velocity from VO.

Yaw and position are not observable from these sensors; the odom frame starts at the first
body pose with yaw 0 (REP-105). Roll and pitch come from the averaged accelerometer, which
at rest measures minus gravity, i.e. "up" in the IMU frame.
"""

from dataclasses import dataclass

from brightvo_core.errors import EstimatorError
import numpy as np


@dataclass(frozen=True)
class InitialState:
    """What the smoother is seeded with, and how far to trust each part."""

    R_world_body: np.ndarray
    velocity_world_m_s: np.ndarray
    gyro_bias_rad_s: np.ndarray
    accel_bias_m_s2: np.ndarray
    still: bool
    roll_pitch_sigma_rad: float
    velocity_sigma_m_s: float
    gyro_bias_sigma_rad_s: float
    # a joint covariance of start_jacobian's coordinates (11 x 11), where one is known (the
    # alignment): it replaces the three sigmas, which lose how tilt, speed and biases go
    # together
    covariance: np.ndarray = None


def start_jacobian(R_world_body, velocity_world):
    """
    Return the map from a state's tangent to its start coordinates (11 x 15).

    The coordinates that a new world frame leaves unchanged (its yaw and origin are chosen,
    not known): tilt (2), body-frame velocity (3), accel bias (3), gyro bias (3). The
    tangent: pose (rotation, translation), velocity, bias (accel, gyro); GTSAM perturbs a
    pose in the body frame, R Exp(w). Tilt: the rotation about the two body axes
    perpendicular to up (about up is yaw). The body-frame velocity R^T v changes by
    R^T dv + [R^T v]x w.
    """
    R = np.asarray(R_world_body, float)
    up = R.T @ np.array([0.0, 0.0, 1.0])
    a = np.cross(up, [1.0, 0.0, 0.0] if abs(up[0]) < 0.9 else [0.0, 1.0, 0.0])
    a /= np.linalg.norm(a)
    x, y, z = R.T @ np.asarray(velocity_world, float)
    M = np.zeros((11, 15))
    M[0:2, 0:3] = [a, np.cross(up, a)]
    M[2:5, 0:3] = [[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]]
    M[2:5, 6:9] = R.T
    M[5:11, 9:15] = np.eye(6)
    return M


def gravity_aligned_rotation(up_body):
    """R_world_body with yaw 0 that maps the measured up direction (body frame) onto +z."""
    f = np.asarray(up_body, float)
    if np.linalg.norm(f) < 1e-6:
        raise EstimatorError('cannot align with gravity: zero specific force')
    roll = np.arctan2(f[1], f[2])
    pitch = np.arctan2(-f[0], np.hypot(f[1], f[2]))
    cr, sr, cp, sp = np.cos(roll), np.sin(roll), np.cos(pitch), np.sin(pitch)
    R_pitch = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    R_roll = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    return R_pitch @ R_roll


def is_still(samples, backend):
    """Whether IMU samples look like a vehicle at rest (low spread of both sensors)."""
    if len(samples) < 10:
        return False
    gyro = np.array([s.gyro_rad_s for s in samples])
    accel = np.array([s.accel_m_s2 for s in samples])
    return bool(np.linalg.norm(gyro.std(axis=0)) < backend.still_gyro_std_rad_s
                and np.linalg.norm(accel.std(axis=0)) < backend.still_accel_std_m_s2)


def initial_state(imu_samples, T_body_imu, backend, vo_velocity_body=None,
                  camera_moving=False):
    """
    Seed from the IMU samples of the init window (and the first VO motion when moving).

    Still: a quiet IMU, unless the camera sees motion (``camera_moving``: a car cruising on a
    smooth road is as quiet as a parked one); then gravity and gyro bias from the averages,
    zero velocity, tight priors. Moving:
    gravity from the averaged accelerometer (biased by the car's own acceleration, so a loose
    prior), velocity from the first VO displacement, gyro bias loosely around zero.
    """
    R_bi = np.asarray(T_body_imu, float)[:3, :3]
    if len(imu_samples) == 0:
        raise EstimatorError('no IMU samples to initialise from')
    gyro = np.mean([s.gyro_rad_s for s in imu_samples], axis=0)
    accel = np.mean([s.accel_m_s2 for s in imu_samples], axis=0)
    R_world_body = gravity_aligned_rotation(R_bi @ accel)
    if is_still(imu_samples, backend) and not camera_moving:
        return InitialState(R_world_body, np.zeros(3), gyro, np.zeros(3), True,
                            backend.prior_roll_pitch_sigma_rad, backend.prior_velocity_sigma_m_s,
                            backend.prior_gyro_bias_sigma_rad_s)
    if vo_velocity_body is not None:
        velocity, velocity_sigma = R_world_body @ vo_velocity_body, \
            backend.moving_start_velocity_sigma_m_s
    else:  # moving, and no metric camera motion: the speed is anybody's guess at first
        velocity, velocity_sigma = np.zeros(3), backend.max_speed_m_s / 2
    return InitialState(R_world_body, velocity, np.zeros(3), np.zeros(3), False,
                        10 * backend.prior_roll_pitch_sigma_rad, velocity_sigma,
                        backend.max_gyro_bias_rad_s / 5)
