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

"""NEES: errors drawn from the covariance give 3 and 1; the alignment keeps roll and pitch."""

from brightvo_core.evaluation.consistency import first_pose_alignment, nees
from brightvo_core.evaluation.trajectory import Trajectory
from brightvo_core.geometry import make_transform, so3_exp
import numpy as np
import pytest


def _drive(n=2000):
    """Return a wandering reference trajectory with 10 Hz stamps."""
    t = np.arange(n) * 0.1
    poses = np.stack([make_transform(so3_exp([0.02 * np.sin(s), 0.01, 0.3 * s]),
                                     [10 * np.cos(0.1 * s), 10 * np.sin(0.1 * s), 0.1 * s])
                      for s in t])
    return Trajectory(poses, (t * 1e9).astype(np.int64) + 5_000_000_000)


def _estimate(ref, sigmas, T_frame, seed=0):
    """Return (estimate in another frame with errors drawn from sigmas, covariances)."""
    rng = np.random.default_rng(seed)
    cov = np.diag(np.asarray(sigmas, float) ** 2)
    poses = []
    for i, T in enumerate(ref.poses):
        e = rng.multivariate_normal(np.zeros(6), cov) if i else np.zeros(6)
        noisy = make_transform(so3_exp(e[3:]) @ T[:3, :3], T[:3, 3] + e[:3])
        poses.append(T_frame @ noisy)
    R2 = np.kron(np.eye(2), T_frame[:3, :3])  # the covariance in the estimate's world axes
    covs = np.stack([R2 @ cov @ R2.T] * len(poses))
    return Trajectory(np.stack(poses), ref.stamps_ns), covs


def test_errors_drawn_from_the_covariance_give_the_degrees_of_freedom():
    ref = _drive()
    T_frame = make_transform(so3_exp([0.0, 0.0, 2.0]), [3.0, -7.0, 1.0])  # yaw + shift
    est, covs = _estimate(ref, [0.3, 0.2, 0.1, 0.01, 0.01, 0.02], T_frame)
    result = nees(est, covs, ref, 1_000_000).summary()
    assert result['nees_poses'] == len(ref)
    assert result['nees_position_mean'] == pytest.approx(3.0, rel=0.1)
    assert result['nees_yaw_mean'] == pytest.approx(1.0, rel=0.1)
    assert result['nees_position_in_95pct'] == pytest.approx(0.95, abs=0.02)


def test_an_overconfident_covariance_shows():
    ref = _drive()
    est, covs = _estimate(ref, [0.3, 0.2, 0.1, 0.01, 0.01, 0.02], np.eye(4))
    result = nees(est, covs / 10.0, ref, 1_000_000).summary()
    assert result['nees_position_mean'] == pytest.approx(30.0, rel=0.1)
    assert result['nees_yaw_mean'] == pytest.approx(10.0, rel=0.1)


def test_the_alignment_fixes_position_and_yaw_only():
    # a start 0.1 rad off in roll is an error of the estimator: it must not be aligned away
    T_ref0 = make_transform(so3_exp([0.0, 0.0, 0.5]), [1.0, 2.0, 3.0])
    T_est0 = make_transform(so3_exp([0.1, 0.0, 0.0]) @ so3_exp([0.0, 0.0, -1.0]),
                            [0.0, 0.0, 0.0])
    T = first_pose_alignment(T_est0, T_ref0)
    aligned = T @ T_ref0
    assert np.allclose(aligned[:3, 3], 0.0)
    assert np.allclose(T[2, :3], [0.0, 0.0, 1.0])  # z stays up
    R_err = T_est0[:3, :3] @ aligned[:3, :3].T
    assert np.allclose(np.degrees(np.arccos((np.trace(R_err) - 1) / 2)), np.degrees(0.1),
                       atol=0.2)
