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
SE(3)/SO(3) helpers and the project's frame and ordering conventions, in one place.

Transforms are 4x4 homogeneous matrices named ``T_a_b``: they map points from frame b to frame a.
Quaternion order is always in the name: ``quat_xyzw`` (ROS) or ``quat_wxyz`` (GTSAM, Eigen ctor).
Pose covariances are 6x6; GTSAM orders the tangent space [rotation, translation] and ROS
messages order it [translation, rotation]. ``covariance_gtsam_to_ros`` and
``covariance_ros_to_gtsam`` are the only place that converts between the two.
"""

from brightvo_core.errors import GeometryError
import numpy as np

# Rotation from a camera optical frame (z forward, x right, y down) to a REP-103 body frame
# (x forward, y left, z up) for a camera looking straight ahead: a fixed relabelling of axes.
R_BODY_OPTICAL = np.array([[0.0, 0.0, 1.0],
                           [-1.0, 0.0, 0.0],
                           [0.0, -1.0, 0.0]])

_ORTHONORMAL_TOL = 1e-6
# Swaps the two 3x3 blocks of a 6-vector: [a, b] <-> [b, a]. Its own inverse.
_SWAP_HALVES = np.block([[np.zeros((3, 3)), np.eye(3)], [np.eye(3), np.zeros((3, 3))]])


def check_rotation(R, name='rotation'):
    """Return R as a float 3x3 array, raising GeometryError when it is not a rotation matrix."""
    R = np.asarray(R, dtype=float)
    if R.shape != (3, 3) or not np.all(np.isfinite(R)):
        raise GeometryError(f'{name}: expected a finite 3x3 matrix, got shape {R.shape}')
    if (np.abs(R @ R.T - np.eye(3)).max() > _ORTHONORMAL_TOL * 100
            or np.linalg.det(R) < 0.0):
        raise GeometryError(f'{name}: not a rotation matrix (R R^T != I or det < 0)')
    return R


def check_transform(T, name='transform'):
    """Return T as a float 4x4 array, raising GeometryError when it is not a rigid transform."""
    T = np.asarray(T, dtype=float)
    if T.shape != (4, 4) or not np.all(np.isfinite(T)):
        raise GeometryError(f'{name}: expected a finite 4x4 matrix, got shape {T.shape}')
    if np.abs(T[3] - (0.0, 0.0, 0.0, 1.0)).max() > _ORTHONORMAL_TOL:
        raise GeometryError(f'{name}: last row must be [0, 0, 0, 1]')
    check_rotation(T[:3, :3], name)
    return T


def make_transform(R, t):
    """Build a 4x4 transform from a 3x3 rotation and a 3-vector translation."""
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = np.asarray(t, dtype=float).reshape(3)
    return T


def invert_transform(T):
    """Inverse of a rigid transform, using R^T instead of a general matrix inverse."""
    T = np.asarray(T, dtype=float)
    inv = np.eye(4)
    inv[:3, :3] = T[:3, :3].T
    inv[:3, 3] = -T[:3, :3].T @ T[:3, 3]
    return inv


def relative_transform(T_w_a, T_w_b):
    """T_a_b from two poses in a common frame w."""
    return invert_transform(T_w_a) @ np.asarray(T_w_b, dtype=float)


def adjoint_rot_trans(T):
    """6x6 adjoint of a transform in GTSAM's [rotation, translation] tangent order."""
    T = np.asarray(T, dtype=float)
    R = T[:3, :3]
    Ad = np.zeros((6, 6))
    Ad[:3, :3] = Ad[3:, 3:] = R
    Ad[3:, :3] = skew(T[:3, 3]) @ R
    return Ad


def compose_with_covariance(T_a_b, cov_a_b, T_b_c, cov_b_c):
    """
    T_a_c = T_a_b T_b_c and its covariance, the two motions independent.

    Right perturbations ([rotation, translation] order): T exp(xi). The first motion's error
    moves through T_b_c into the tangent at T_a_c: xi_ac = Ad(T_b_c^-1) xi_ab + xi_bc.
    """
    Ad = adjoint_rot_trans(invert_transform(T_b_c))
    return (np.asarray(T_a_b, float) @ np.asarray(T_b_c, float),
            Ad @ np.asarray(cov_a_b, float) @ Ad.T + np.asarray(cov_b_c, float))


def quat_xyzw_to_wxyz(q_xyzw):
    """Reorder a quaternion (or an Nx4 array of them) from ROS xyzw to wxyz."""
    q = np.asarray(q_xyzw, dtype=float)
    return q[..., [3, 0, 1, 2]]


def quat_wxyz_to_xyzw(q_wxyz):
    """Reorder a quaternion (or an Nx4 array of them) from wxyz to ROS xyzw."""
    q = np.asarray(q_wxyz, dtype=float)
    return q[..., [1, 2, 3, 0]]


def rotation_from_quat_xyzw(q_xyzw):
    """Rotation matrix of a quaternion in ROS order; the quaternion is normalised first."""
    q = np.asarray(q_xyzw, dtype=float).reshape(4)
    norm = np.linalg.norm(q)
    if not np.isfinite(norm) or norm < 1e-9:
        raise GeometryError(f'quaternion {q.tolist()} is zero or not finite')
    x, y, z, w = q / norm
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])


def quat_xyzw_from_rotation(R):
    """Return the unit quaternion (ROS order, w >= 0) of a rotation (Shepperd's method)."""
    R = np.asarray(R, dtype=float)
    trace = np.trace(R)
    # Pick the largest of w, x, y, z to divide by, which keeps the result accurate.
    candidates = [trace, R[0, 0], R[1, 1], R[2, 2]]
    k = int(np.argmax(candidates))
    if k == 0:
        s = 2.0 * np.sqrt(max(1.0 + trace, 0.0))
        q = [(R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s, s / 4]
    elif k == 1:
        s = 2.0 * np.sqrt(max(1.0 + R[0, 0] - R[1, 1] - R[2, 2], 0.0))
        q = [s / 4, (R[0, 1] + R[1, 0]) / s, (R[0, 2] + R[2, 0]) / s, (R[2, 1] - R[1, 2]) / s]
    elif k == 2:
        s = 2.0 * np.sqrt(max(1.0 + R[1, 1] - R[0, 0] - R[2, 2], 0.0))
        q = [(R[0, 1] + R[1, 0]) / s, s / 4, (R[1, 2] + R[2, 1]) / s, (R[0, 2] - R[2, 0]) / s]
    else:
        s = 2.0 * np.sqrt(max(1.0 + R[2, 2] - R[0, 0] - R[1, 1], 0.0))
        q = [(R[0, 2] + R[2, 0]) / s, (R[1, 2] + R[2, 1]) / s, s / 4, (R[1, 0] - R[0, 1]) / s]
    q = np.asarray(q)
    q /= np.linalg.norm(q)
    return -q if q[3] < 0 else q


def skew(v):
    """Return the 3x3 matrix [v]x with [v]x u = v x u."""
    x, y, z = np.asarray(v, dtype=float).reshape(3)
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def so3_exp(rotvec):
    """Rotation matrix of a rotation vector (axis * angle in rad), Rodrigues' formula."""
    w = np.asarray(rotvec, dtype=float).reshape(3)
    theta = np.linalg.norm(w)
    K = skew(w)
    if theta < 1e-8:
        return np.eye(3) + K + 0.5 * K @ K
    return (np.eye(3) + np.sin(theta) / theta * K
            + (1.0 - np.cos(theta)) / theta ** 2 * K @ K)


def so3_log(R):
    """Rotation vector (rad) of a rotation matrix; stable near 0 and near pi."""
    q = quat_xyzw_from_rotation(R)
    xyz_norm = np.linalg.norm(q[:3])
    if xyz_norm < 1e-12:
        return np.zeros(3)
    angle = 2.0 * np.arctan2(xyz_norm, q[3])
    return q[:3] / xyz_norm * angle


def yaw_of(R):
    """Return the heading (rad) of a rotation matrix: its turn about the world z axis."""
    return float(np.arctan2(R[1, 0], R[0, 0]))


def yaw_rotation(yaw_rad):
    """Return the rotation matrix of a turn by yaw_rad about z."""
    c, s = np.cos(yaw_rad), np.sin(yaw_rad)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def rotation_angle_rad(R):
    """Angle of a rotation matrix in [0, pi], with the trace clipped against round-off."""
    cos_angle = np.clip((np.trace(np.asarray(R, dtype=float)) - 1.0) / 2.0, -1.0, 1.0)
    return float(np.arccos(cos_angle))


def _check_covariance(cov):
    cov = np.asarray(cov, dtype=float)
    if cov.shape == (36,):
        cov = cov.reshape(6, 6)
    if cov.shape != (6, 6):
        raise GeometryError(f'pose covariance: expected 6x6 or 36 values, got shape {cov.shape}')
    return cov


def pose_covariance_body_to_world(R_world_body, cov_rot_trans):
    """
    Rotate a body-frame pose covariance (GTSAM's right perturbation) into world axes.

    For T = T_hat exp(xi), the world position error is R dp and the world rotation error
    R dtheta, so both blocks turn by R; the order stays [rotation, translation].
    """
    return rotate_pose_covariance(R_world_body, cov_rot_trans)


def rotate_pose_covariance(R_new_old, cov):
    """Turn a 6x6 pose covariance into other axes (either block order: both halves turn)."""
    cov = _check_covariance(cov)
    R2 = np.kron(np.eye(2), np.asarray(R_new_old, dtype=float))
    return R2 @ cov @ R2.T


def covariance_gtsam_to_ros(cov_rot_trans):
    """6x6 covariance in GTSAM's [rotation, translation] order -> ROS [translation, rotation]."""
    cov = _check_covariance(cov_rot_trans)
    return _SWAP_HALVES @ cov @ _SWAP_HALVES.T


def covariance_ros_to_gtsam(cov_trans_rot):
    """6x6 covariance in ROS [translation, rotation] order -> GTSAM [rotation, translation]."""
    cov = _check_covariance(cov_trans_rot)
    return _SWAP_HALVES @ cov @ _SWAP_HALVES.T
