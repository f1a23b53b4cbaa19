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
from brightvo_core.geometry import (
    adjoint_rot_trans,
    check_transform,
    compose_with_covariance,
    covariance_gtsam_to_ros,
    covariance_ros_to_gtsam,
    invert_transform,
    make_transform,
    quat_wxyz_to_xyzw,
    quat_xyzw_from_rotation,
    quat_xyzw_to_wxyz,
    R_BODY_OPTICAL,
    rotation_angle_rad,
    rotation_from_quat_xyzw,
    so3_exp,
    so3_log,
)
import numpy as np
import pytest


def random_rotations(n, seed=0):
    rng = np.random.default_rng(seed)
    return [so3_exp(rng.normal(size=3) * rng.uniform(0, np.pi)) for _ in range(n)]


def test_quaternion_order_conversion_is_a_pure_reorder():
    q_xyzw = np.array([0.1, 0.2, 0.3, 0.9])
    assert quat_xyzw_to_wxyz(q_xyzw).tolist() == [0.9, 0.1, 0.2, 0.3]
    assert quat_wxyz_to_xyzw(quat_xyzw_to_wxyz(q_xyzw)).tolist() == q_xyzw.tolist()


def test_quaternion_of_a_known_rotation():
    # 90 deg about z: x -> y
    R = rotation_from_quat_xyzw([0, 0, np.sin(np.pi / 4), np.cos(np.pi / 4)])
    np.testing.assert_allclose(R @ [1, 0, 0], [0, 1, 0], atol=1e-12)


def test_quaternion_matches_gtsam_wxyz():
    gtsam = pytest.importorskip('gtsam')
    for R in random_rotations(20):
        q = gtsam.Rot3(R).toQuaternion()
        wxyz = np.array([q.w(), q.x(), q.y(), q.z()])
        ours = quat_xyzw_to_wxyz(quat_xyzw_from_rotation(R))
        assert np.allclose(ours, wxyz, atol=1e-9) or np.allclose(ours, -wxyz, atol=1e-9)


@pytest.mark.parametrize('angle', [0.0, 1e-9, 0.3, np.pi / 2, np.pi - 1e-6, np.pi])
def test_rotation_quaternion_round_trip_including_near_pi(angle):
    axis = np.array([1.0, -2.0, 0.5]) / np.linalg.norm([1.0, -2.0, 0.5])
    R = so3_exp(axis * angle)
    q = quat_xyzw_from_rotation(R)
    assert q[3] >= 0
    np.testing.assert_allclose(rotation_from_quat_xyzw(q), R, atol=1e-9)
    assert rotation_angle_rad(R) == pytest.approx(angle, abs=1e-6)


def test_so3_log_inverts_exp():
    for R in random_rotations(50, seed=3):
        np.testing.assert_allclose(so3_exp(so3_log(R)), R, atol=1e-9)


def test_invert_transform():
    T = make_transform(random_rotations(1)[0], [1.0, -2.0, 3.0])
    np.testing.assert_allclose(invert_transform(T) @ T, np.eye(4), atol=1e-12)


def test_check_transform_rejects_non_rigid():
    T = np.eye(4)
    T[0, 0] = 2.0
    with pytest.raises(GeometryError, match='not a rotation'):
        check_transform(T)
    with pytest.raises(GeometryError, match='4x4'):
        check_transform(np.eye(3))


def test_optical_to_body_rotation_maps_axes_as_rep103():
    # camera z (forward) is body x, camera x (right) is body -y, camera y (down) is body -z
    np.testing.assert_allclose(R_BODY_OPTICAL @ [0, 0, 1], [1, 0, 0])
    np.testing.assert_allclose(R_BODY_OPTICAL @ [1, 0, 0], [0, -1, 0])
    np.testing.assert_allclose(R_BODY_OPTICAL @ [0, 1, 0], [0, 0, -1])
    assert np.linalg.det(R_BODY_OPTICAL) == pytest.approx(1.0)


def test_covariance_order_conversion():
    # GTSAM [rot, trans]: give rotation variances 1,2,3 and translation variances 10,20,30,
    # and a rotation-x / translation-y correlation.
    gtsam_cov = np.diag([1.0, 2.0, 3.0, 10.0, 20.0, 30.0])
    gtsam_cov[0, 4] = gtsam_cov[4, 0] = 0.5
    ros_cov = covariance_gtsam_to_ros(gtsam_cov)
    assert np.diag(ros_cov).tolist() == [10.0, 20.0, 30.0, 1.0, 2.0, 3.0]
    assert ros_cov[1, 3] == ros_cov[3, 1] == 0.5  # trans-y (1) with rot-x (3)
    np.testing.assert_array_equal(covariance_ros_to_gtsam(ros_cov), gtsam_cov)
    np.testing.assert_array_equal(covariance_gtsam_to_ros(ros_cov.reshape(-1)).shape, (6, 6))


def test_covariance_order_matches_gtsam_pose3_tangent():
    gtsam = pytest.importorskip('gtsam')
    # A noise model built in GTSAM order: first three sigmas are rotation.
    sigmas = np.array([0.01, 0.02, 0.03, 1.0, 2.0, 3.0])
    noise = gtsam.noiseModel.Diagonal.Sigmas(sigmas)
    graph = gtsam.NonlinearFactorGraph()
    graph.add(gtsam.PriorFactorPose3(0, gtsam.Pose3(), noise))
    values = gtsam.Values()
    values.insert(0, gtsam.Pose3())
    cov = gtsam.Marginals(graph, values).marginalCovariance(0)
    ros = covariance_gtsam_to_ros(cov)
    np.testing.assert_allclose(np.sqrt(np.diag(ros)), [1.0, 2.0, 3.0, 0.01, 0.02, 0.03])


def test_covariance_bad_shape():
    with pytest.raises(GeometryError):
        covariance_gtsam_to_ros(np.eye(3))


def test_adjoint_is_gtsams():
    gtsam = pytest.importorskip('gtsam')
    T = make_transform(so3_exp([0.3, -0.2, 1.1]), [1.0, -2.0, 0.5])
    np.testing.assert_allclose(adjoint_rot_trans(T), gtsam.Pose3(T).AdjointMap(), atol=1e-12)


def test_composed_covariance_matches_sampled_motions():
    """Two uncertain motions in a row: the composed covariance is what sampling gives."""
    gtsam = pytest.importorskip('gtsam')
    rng = np.random.default_rng(3)
    T_ab = make_transform(so3_exp([0.05, 0.4, -0.1]), [2.0, 0.1, 0.3])
    T_bc = make_transform(so3_exp([-0.2, 0.1, 0.3]), [1.5, -0.4, 0.2])
    cov_ab = np.diag([4e-4, 1e-4, 9e-4, 0.04, 0.01, 0.02])
    cov_bc = np.diag([1e-4, 4e-4, 1e-4, 0.01, 0.03, 0.01])
    T_ac, cov_ac = compose_with_covariance(T_ab, cov_ab, T_bc, cov_bc)
    np.testing.assert_allclose(T_ac, T_ab @ T_bc)

    def perturbed(T, cov, n):
        xi = rng.multivariate_normal(np.zeros(6), cov, n)
        return [T @ gtsam.Pose3.Expmap(x).matrix() for x in xi]

    n = 20_000
    errors = np.array([gtsam.Pose3.Logmap(gtsam.Pose3(np.linalg.inv(T_ac) @ a @ b))
                       for a, b in zip(perturbed(T_ab, cov_ab, n), perturbed(T_bc, cov_bc, n),
                                       strict=True)])
    sampled = np.cov(errors.T)
    scale = np.sqrt(np.outer(np.diag(cov_ac), np.diag(cov_ac)))
    # within sampling error (about 1 % of each variance at 20k samples), the rotation's
    # effect on the translation included: without the adjoint the x-z terms are off by 2x
    np.testing.assert_allclose(sampled / scale, cov_ac / scale, atol=0.04)
