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
Simulated IMU readings consistent with a CarMotion.

Specific force with gravity, angular rate, white noise and bias random walks from the IMU noise
config, at the IMU's mounting.
"""

from dataclasses import dataclass

from brightvo_core.datasets.simulator.motion import GRAVITY_WORLD_M_S2
from brightvo_core.types import ImuSample
import numpy as np


@dataclass(frozen=True)
class ImuTruth:
    """What the simulated IMU really had: its biases at each sample (for tests and plots)."""

    t_ns: np.ndarray
    gyro_bias_rad_s: np.ndarray
    accel_bias_m_s2: np.ndarray


def ideal_imu(motion_samples, T_body_imu):
    """
    Noise-free gyro (rad/s) and accelerometer (m/s^2) readings in the IMU frame, (N, 3) each.

    The accelerometer measures R_world_imu^T (a_imu - g); at a lever arm r from the body origin
    the IMU's acceleration adds alpha x r + omega x (omega x r).
    """
    R_bi, r = T_body_imu[:3, :3], T_body_imu[:3, 3]
    w, w_dot = motion_samples.omega_body_rad_s, motion_samples.omega_dot_body_rad_s2
    lever_body = np.cross(w_dot, r) + np.cross(w, np.cross(w, r))
    R_wb = motion_samples.T_world_body[:, :3, :3]
    accel_world = motion_samples.accel_world_m_s2 + np.einsum('nij,nj->ni', R_wb, lever_body)
    specific_body = np.einsum('nji,nj->ni', R_wb, accel_world - GRAVITY_WORLD_M_S2)
    return w @ R_bi, specific_body @ R_bi  # row-vector form of R_bi^T x


def simulate_imu(motion, imu_config, rate_hz=200.0, T_body_imu=None, seed=0, t0_ns=0,
                 initial_gyro_bias_rad_s=(0.0, 0.0, 0.0),
                 initial_accel_bias_m_s2=(0.0, 0.0, 0.0), noise=True):
    """
    Return ([ImuSample], ImuTruth) for the whole motion at ``rate_hz``, deterministic per seed.

    Discrete white noise has sigma = density * sqrt(rate); biases walk by
    walk_density * sqrt(dt) per sample.
    """
    T_body_imu = np.eye(4) if T_body_imu is None else np.asarray(T_body_imu, float)
    dt_ns = round(1e9 / rate_hz)
    n = int(motion.duration_s * 1e9 // dt_ns) + 1
    t_ns = np.arange(n, dtype=np.int64) * dt_ns
    gyro, accel = ideal_imu(motion.sample(t_ns / 1e9), T_body_imu)
    rng = np.random.default_rng(seed)
    dt = dt_ns / 1e9
    gyro_bias = np.asarray(initial_gyro_bias_rad_s, float) + np.cumsum(
        rng.normal(0, imu_config.gyro_bias_walk_rad_s2_sqrthz * np.sqrt(dt), (n, 3)), axis=0)
    accel_bias = np.asarray(initial_accel_bias_m_s2, float) + np.cumsum(
        rng.normal(0, imu_config.accel_bias_walk_m_s3_sqrthz * np.sqrt(dt), (n, 3)), axis=0)
    gyro_white = rng.normal(0, imu_config.gyro_noise_rad_s_sqrthz / np.sqrt(dt), (n, 3))
    accel_white = rng.normal(0, imu_config.accel_noise_m_s2_sqrthz / np.sqrt(dt), (n, 3))
    if noise:
        gyro, accel = gyro + gyro_bias + gyro_white, accel + accel_bias + accel_white
    else:
        gyro_bias, accel_bias = np.zeros((n, 3)), np.zeros((n, 3))
    samples = [ImuSample(int(t0_ns + t), g, a, 'imu')
               for t, g, a in zip(t_ns, gyro, accel, strict=True)]
    return samples, ImuTruth(t0_ns + t_ns, gyro_bias, accel_bias)
