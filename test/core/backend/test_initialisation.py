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

from pathlib import Path

from brightvo_core.backend.initialisation import (
    gravity_aligned_rotation,
    initial_state,
    is_still,
    start_jacobian,
)
from brightvo_core.backend.smoother import _joint_priors, _state_values
from brightvo_core.config import BackendConfig
from brightvo_core.datasets.rosbag import write_from
from brightvo_core.errors import EstimatorError
from brightvo_core.geometry import make_transform, so3_exp
from brightvo_core.types import ImuSample
import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[3]


def still_samples(R_world_imu, gyro_bias, n=200, seed=0, accel_noise=0.02, gyro_noise=0.003):
    rng = np.random.default_rng(seed)
    up_imu = R_world_imu.T @ [0.0, 0.0, 9.81]  # at rest the accelerometer reads "up"
    return [ImuSample(i * 5_000_000, gyro_bias + rng.normal(0, gyro_noise, 3),
                      up_imu + rng.normal(0, accel_noise, 3)) for i in range(n)]


def test_gravity_alignment_recovers_roll_and_pitch_with_zero_yaw():
    R_true = so3_exp([0.05, -0.08, 0.0])
    R = gravity_aligned_rotation(R_true.T @ [0, 0, 9.81])
    np.testing.assert_allclose(R @ (R_true.T @ [0, 0, 1.0]), [0, 0, 1.0], atol=1e-12)
    assert np.arctan2(R[1, 0], R[0, 0]) == pytest.approx(0.0, abs=1e-12)


def test_still_start_takes_gyro_bias_and_gravity_from_the_averages():
    # a tilted IMU mounted with a yaw relative to the body, several deg/s of gyro bias
    T_body_imu = make_transform(so3_exp([0.0, 0.0, 0.3]), [0.2, 0.0, 0.1])
    R_world_body = so3_exp([0.03, 0.06, 0.0])
    bias = np.radians([3.0, -2.0, 4.0])
    samples = still_samples(R_world_body @ T_body_imu[:3, :3], bias)
    init = initial_state(samples, T_body_imu, BackendConfig())
    assert init.still
    np.testing.assert_allclose(init.gyro_bias_rad_s, bias, atol=1e-3)
    # yaw is a convention (0 at the start); the up direction in the body frame must agree
    np.testing.assert_allclose(init.R_world_body.T @ [0, 0, 1], R_world_body.T @ [0, 0, 1],
                               atol=2e-3)
    np.testing.assert_array_equal(init.velocity_world_m_s, np.zeros(3))


def test_moving_start_takes_velocity_from_vo_and_loosens_priors():
    rng = np.random.default_rng(1)
    samples = [ImuSample(i * 5_000_000, rng.normal(0, 0.2, 3), [1.5, 0.0, 9.81]
                         + rng.normal(0, 0.5, 3)) for i in range(200)]
    assert not is_still(samples, BackendConfig())
    init = initial_state(samples, np.eye(4), BackendConfig(), vo_velocity_body=[10.0, 0, 0])
    assert not init.still
    forward_world = init.R_world_body @ [1.0, 0, 0]
    assert forward_world @ init.velocity_world_m_s == pytest.approx(10.0, rel=1e-9)
    assert init.velocity_sigma_m_s >= 1.0
    assert init.roll_pitch_sigma_rad > BackendConfig().prior_roll_pitch_sigma_rad


def test_no_samples_is_an_estimator_error():
    with pytest.raises(EstimatorError, match='no IMU samples'):
        initial_state([], np.eye(4), BackendConfig())


def test_a_quiet_imu_with_a_moving_camera_is_a_cruise_not_a_stop():
    samples = still_samples(np.eye(3), np.zeros(3))
    assert is_still(samples, BackendConfig())
    init = initial_state(samples, np.eye(4), BackendConfig(), vo_velocity_body=[8.0, 0, 0],
                         camera_moving=True)
    assert not init.still and init.velocity_world_m_s[0] == pytest.approx(8.0)


@pytest.mark.parametrize('frontend, bound_m', [('tracks', 0.5), ('geometric', 2.0)])
def test_a_stereo_start_while_cruising(tmp_path, frontend, bound_m):
    # 6 s into the day drive the car cruises on a smooth road, its IMU as quiet as at rest:
    # taken for standing, the start got zero velocity (+- 5 cm/s) and tracks ended 5.1 m off;
    # measured since: tracks 0.21 m, geometric 1.03 m (0.23 and 1.03 m with the 1.5 s lag)
    from brightvo_core import runner
    from brightvo_core.config import load_config

    bag = write_from(ROOT / 'bags' / 'sim_day.mcap', tmp_path / 'cruise.mcap', 6.0)
    config = runner.bag_extrinsics(bag, load_config(ROOT / 'config' / 'sim.yaml'))
    result = runner.run_pass(bag, config, runner.make_frontend(frontend, bag, config))
    assert np.linalg.norm(result.states[0].velocity_world_m_s) > 3.0
    odom = runner.metrics_against(result.states, result.ground_truth, config, odom=True)
    assert odom['ate_rmse_m'] < bound_m, odom


def _start_coordinates(R_world_body, velocity_world, R_reference):
    """Tilt of R against R_reference (start_jacobian's axes) and the body velocity."""
    up, up_ref = R_world_body.T @ [0, 0, 1.0], R_reference.T @ [0, 0, 1.0]
    a = start_jacobian(R_reference, np.zeros(3))[0, :3]  # the first tilt axis
    du = up - up_ref  # = up_ref x w for a small body rotation w
    return np.concatenate([[du @ np.cross(up_ref, a), -du @ a], R_world_body.T @ velocity_world])


def test_start_jacobian_matches_finite_differences_of_tilt_and_body_velocity():
    R = so3_exp([0.05, -0.03, 1.2])
    velocity = np.array([3.0, -4.0, 0.2])
    M = start_jacobian(R, velocity)
    rng = np.random.default_rng(0)
    for _ in range(5):
        delta = rng.normal(0, 1e-6, 15)  # pose (rotation, translation), velocity, bias
        moved = _start_coordinates(R @ so3_exp(delta[:3]), velocity + delta[6:9], R)
        still = _start_coordinates(R, velocity, R)
        np.testing.assert_allclose(moved - still, (M @ delta)[:5], rtol=1e-3, atol=1e-11)
        np.testing.assert_array_equal((M @ delta)[5:], delta[9:])  # biases as they are
    # rotating about up moves no tilt
    np.testing.assert_allclose(M[:2, :3] @ (R.T @ [0, 0, 1.0]), 0.0, atol=1e-12)


def test_the_smoother_holds_a_joint_start_covariance_as_given():
    """The joint prior's marginal is the covariance handed over, correlations and all."""
    import gtsam
    from gtsam.symbol_shorthand import B, V, X

    rng = np.random.default_rng(1)
    scale = np.array([0.01] * 2 + [0.2] * 3 + [0.05] * 3 + [1e-3] * 3)
    root = rng.normal(0, 1, (11, 11)) * scale[:, None]
    covariance = root @ root.T + 1e-8 * np.eye(11)
    pose = gtsam.Pose3(gtsam.Rot3(so3_exp([0.02, -0.01, 0.0])), np.zeros(3))
    velocity = np.array([7.0, 0.5, 0.0])
    bias = gtsam.imuBias.ConstantBias(np.array([0.01, 0.0, 0.02]), np.array([0.0, 1e-3, 0.0]))
    graph = _joint_priors(0, pose, velocity, bias, covariance, BackendConfig())
    values = _state_values(0, pose, velocity, bias)
    assert graph.error(values) == pytest.approx(0.0, abs=1e-12)
    joint = gtsam.Marginals(graph, values).jointMarginalCovariance(
        [X(0), V(0), B(0)]).fullMatrix()
    M = start_jacobian(pose.rotation().matrix(), velocity)
    np.testing.assert_allclose(M @ joint @ M.T, covariance, rtol=1e-4, atol=1e-12)
    assert abs(np.corrcoef(root)[0, 5]) > 0.05  # the test's covariance is correlated
