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

"""The simulator's motion and IMU agree with each other (what every other test relies on)."""

from brightvo_core.config import ImuConfig
from brightvo_core.datasets.simulator.imu import simulate_imu
from brightvo_core.datasets.simulator.motion import car_drive, smoothstep
from brightvo_core.geometry import make_transform, so3_exp
from brightvo_core.imu.buffer import ImuBuffer
from brightvo_core.imu.preintegration import preintegrate, preintegration_params
import gtsam
import numpy as np
import pytest


@pytest.fixture(scope='module')
def drive():
    return car_drive(40.0, seed=3, still_start_s=0.0)


def test_smoothstep_is_smooth_at_both_ends():
    s, ds, dds = smoothstep(np.array([0.0, 0.5, 1.0]))
    assert s.tolist() == [0.0, 0.5, 1.0]
    assert ds[0] == ds[2] == 0.0 and dds[0] == dds[2] == 0.0


def test_velocity_acceleration_and_rates_are_the_derivatives_of_the_poses(drive):
    t = np.arange(1.0, 39.0, 0.37)
    h = 1e-4
    a, b = drive.sample(t - h), drive.sample(t + h)
    mid = drive.sample(t)
    velocity = (b.T_world_body[:, :3, 3] - a.T_world_body[:, :3, 3]) / (2 * h)
    np.testing.assert_allclose(velocity, mid.velocity_world_m_s, atol=1e-5)
    accel = (b.velocity_world_m_s - a.velocity_world_m_s) / (2 * h)
    np.testing.assert_allclose(accel, mid.accel_world_m_s2, atol=1e-5)
    dR = (b.T_world_body[:, :3, :3] - a.T_world_body[:, :3, :3]) / (2 * h)
    W = np.einsum('nji,njk->nik', mid.T_world_body[:, :3, :3], dR)  # R^T dR/dt = [w]x
    np.testing.assert_allclose(np.stack([W[:, 2, 1], W[:, 0, 2], W[:, 1, 0]], 1),
                               mid.omega_body_rad_s, atol=1e-6)


def test_drive_is_car_like(drive):
    samples = drive.sample(np.arange(0.0, 40.0, 0.1))
    speed = np.linalg.norm(samples.velocity_world_m_s, axis=1)
    assert speed.max() < 15.0
    body_velocity = np.einsum('nji,nj->ni', samples.T_world_body[:, :3, :3],
                              samples.velocity_world_m_s)
    np.testing.assert_allclose(body_velocity[:, 1:], 0.0, atol=1e-9)  # no side slip
    yaw_change = np.abs(np.diff(np.unwrap(np.arctan2(samples.T_world_body[:, 1, 0],
                                                     samples.T_world_body[:, 0, 0]))))
    assert yaw_change.sum() > np.radians(45)  # it turns
    assert car_drive(40.0, seed=3).sample([10.0]).T_world_body.tolist() == car_drive(
        40.0, seed=3).sample([10.0]).T_world_body.tolist()  # deterministic


@pytest.mark.parametrize('T_body_imu', [np.eye(4),
                                        make_transform(so3_exp([0.02, -0.03, 0.5]), [0, 0, 0])])
def test_noise_free_imu_integrates_to_the_true_pose_after_10_s(drive, T_body_imu):
    config = ImuConfig()
    samples, _ = simulate_imu(drive, config, 200.0, T_body_imu, noise=False)
    buffer = ImuBuffer(config, max_age_s=60.0)
    for s in samples:
        buffer.add(s)
    t0, t1 = 5_000_000_000, 15_000_000_000
    pim = preintegrate(buffer.between(t0, t1), preintegration_params(config, T_body_imu),
                       gtsam.imuBias.ConstantBias())
    start, end = drive.sample([t0 / 1e9]), drive.sample([t1 / 1e9])
    nav = gtsam.NavState(gtsam.Pose3(start.T_world_body[0]), start.velocity_world_m_s[0])
    predicted = pim.predict(nav, gtsam.imuBias.ConstantBias())
    travelled = np.linalg.norm(end.T_world_body[0, :3, 3] - start.T_world_body[0, :3, 3])
    assert travelled > 50.0
    assert np.linalg.norm(predicted.position() - end.T_world_body[0, :3, 3]) < 0.01
    np.testing.assert_allclose(predicted.velocity(), end.velocity_world_m_s[0], atol=2e-3)
    R_err = predicted.attitude().between(gtsam.Rot3(end.T_world_body[0, :3, :3]))
    assert np.linalg.norm(gtsam.Rot3.Logmap(R_err)) < 1e-4


def test_lever_arm_is_simulated_as_a_rigid_body():
    # At a lever arm the IMU feels the centripetal acceleration of the turn: w^2 r.
    motion = car_drive(20.0, seed=5, still_start_s=0.0)
    T_lever = make_transform(np.eye(3), [0.0, 1.0, 0.0])
    plain, _ = simulate_imu(motion, ImuConfig(), 100.0, noise=False)
    offset, _ = simulate_imu(motion, ImuConfig(), 100.0, T_lever, noise=False)
    s = motion.sample(np.array([x.t_ns for x in plain]) / 1e9)
    w = s.omega_body_rad_s
    expected = np.cross(s.omega_dot_body_rad_s2, [0, 1, 0]) + np.cross(w, np.cross(w, [0, 1, 0]))
    got = np.array([b.accel_m_s2 - a.accel_m_s2 for a, b in zip(plain, offset, strict=True)])
    np.testing.assert_allclose(got, expected, atol=1e-9)


def test_imu_noise_has_the_configured_density():
    motion = car_drive(60.0, seed=2)
    config = ImuConfig()
    noisy, truth = simulate_imu(motion, config, 200.0, seed=4)
    ideal, _ = simulate_imu(motion, config, 200.0, noise=False)
    gyro_err = np.array([a.gyro_rad_s - b.gyro_rad_s for a, b in zip(noisy, ideal, strict=True)])
    white = gyro_err - truth.gyro_bias_rad_s
    expected = config.gyro_noise_rad_s_sqrthz * np.sqrt(200.0)
    np.testing.assert_allclose(white.std(axis=0), expected, rtol=0.05)
