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

"""The odom chain: its pose follows the increments, its heading variance adds theirs up."""

from brightvo_core.backend.odom import OdomChain
from brightvo_core.geometry import make_transform, yaw_of, yaw_rotation
import numpy as np
import pytest

STEP_YAW_SIGMA = 0.002  # rad, of each pose's heading (independent poses)


def pose(x, yaw):
    return make_transform(yaw_rotation(yaw), [x, 0.0, 0.0])


def joint(yaw_sigma_prev, yaw_sigma_new, correlation=0.0):
    """12x12 body-tangent covariance of two level poses: heading and 1 cm position each."""
    cov = np.eye(12) * 1e-4
    cov[2, 2], cov[8, 8] = yaw_sigma_prev ** 2, yaw_sigma_new ** 2
    cov[2, 8] = cov[8, 2] = correlation * yaw_sigma_prev * yaw_sigma_new
    return cov


def chained(steps, correlation=0.0):
    chain = OdomChain(bias_correlation_s=1.5)
    chain.advance(None, pose(0, 0), joint(0, STEP_YAW_SIGMA))
    chain.rebase(pose(0, 0))
    for k in range(1, steps + 1):
        chain.advance(pose(k - 1, 0.01 * (k - 1)), pose(k, 0.01 * k),
                      joint(STEP_YAW_SIGMA, STEP_YAW_SIGMA, correlation))
    return chain


def test_odom_follows_the_increments_and_its_heading_variance_adds_theirs_up():
    chain = chained(10)
    np.testing.assert_allclose(yaw_of(chain.T_odom_body[:3, :3]), 0.1, atol=1e-12)
    estimate_cov = np.eye(6) * 1e-4  # ROS order, world axes
    cov = chain.keyframe_covariance(pose(10, 0.1), estimate_cov)
    # each step's turn: the difference of two independent headings
    assert cov[5, 5] == pytest.approx(10 * 2 * STEP_YAW_SIGMA ** 2, rel=1e-9)
    # position: the estimate's own (the odom pose sits on the estimate here)
    np.testing.assert_allclose(cov[:3, :3], estimate_cov[:3, :3], atol=1e-12)
    assert np.all(np.linalg.eigvalsh(cov) > 0)
    # the joint marginal's correlation of two headings makes their difference surer
    correlated = chained(10, correlation=0.9).keyframe_covariance(pose(10, 0.1), estimate_cov)
    assert correlated[5, 5] < 0.2 * cov[5, 5]


def test_a_pose_between_keyframes_adds_its_motion_and_a_new_world_carries_the_error():
    chain = chained(5)
    cov_rel = np.zeros((6, 6))
    cov_rel[2, 2] = 1e-6  # the turn of the motion since the keyframe
    T_odom, yaw_var = chain.reached(pose(5, 0.05), pose(5.5, 0.05), cov_rel)
    np.testing.assert_allclose(T_odom[:3, 3], [5.5, 0, 0], atol=1e-12)
    assert yaw_var == pytest.approx(5 * 2 * STEP_YAW_SIGMA ** 2 + 1e-6, rel=1e-9)
    before = chain.keyframe_covariance(pose(5, 0.05), np.eye(6) * 1e-4)
    # a reset: a new world frame whose origin is the current pose; odom keeps its error
    chain.rebase(pose(0, 0))
    after = chain.keyframe_covariance(pose(0, 0), np.eye(6) * 1e-6)
    assert np.all(np.diag(after)[:3] >= np.diag(before)[:3])
    assert after[5, 5] == pytest.approx(before[5, 5], rel=1e-9)


def with_bias(turn_sigma, bias_sigma, explained):
    """18x18: two level poses and the new bias; the new heading correlates with the gyro z bias."""
    cov = np.eye(18) * 1e-4
    cov[:12, :12] = joint(0.0, turn_sigma)
    cov[17, 17] = bias_sigma ** 2
    cov[8, 17] = cov[17, 8] = explained * bias_sigma  # explained: sigma of the turn it explains
    return cov


@pytest.mark.parametrize('tau_s', [1e9, 0.3])
def test_the_bias_explained_part_of_each_turn_correlates_with_the_turns_before(tau_s):
    turn, bias, explained, dt, steps = 1e-3, 2e-4, 4e-4, 0.1, 20
    chain = OdomChain(bias_correlation_s=tau_s)
    chain.advance(None, pose(0, 0), with_bias(turn, bias, explained))
    chain.rebase(pose(0, 0))
    for k in range(1, steps + 1):
        chain.advance(pose(k - 1, 0), pose(k, 0), with_bias(turn, bias, explained), dt)
    yaw_var = chain.keyframe_covariance(pose(steps, 0), np.eye(6) * 1e-4)[5, 5]
    # the turns' own variances, and twice each pair's covariance through the bias
    lags = np.subtract.outer(np.arange(steps), np.arange(steps))
    pairs = np.exp(-dt * lags[lags > 0] / tau_s).sum()
    assert yaw_var == pytest.approx(steps * turn ** 2 + 2 * explained ** 2 * pairs, rel=1e-9)
    # a new start's bias error is its own: the sum starts again
    chain.rebase(pose(0, 0))
    before = chain.keyframe_covariance(pose(0, 0), np.eye(6) * 1e-4)[5, 5]
    chain.advance(pose(0, 0), pose(1, 0), with_bias(turn, bias, explained), dt)
    after = chain.keyframe_covariance(pose(1, 0), np.eye(6) * 1e-4)[5, 5]
    assert after - before == pytest.approx(turn ** 2, rel=1e-9)
