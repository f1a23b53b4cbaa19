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
Consistency of an estimate's covariance: normalised estimation error squared (NEES).

An estimator whose covariance describes its errors has a mean position NEES of 3 (3 dof) and
a mean yaw NEES of 1. Much more: it is overconfident (a navigation stack trusts it too much);
much less: it is too timid (fusion throws information away).

The reference is aligned to the estimate at the first matched pose by position and yaw
only: that is the estimator's own gauge (its start fixes position and heading; roll and pitch
come from gravity, with their own uncertainty, so an error there must show up). A best-fit
alignment of the whole trajectory would hide the drift the covariance should describe.
"""

from dataclasses import dataclass

from brightvo_core.evaluation.association import associate
from brightvo_core.geometry import so3_log, yaw_of, yaw_rotation
import numpy as np


@dataclass(frozen=True)
class NeesResult:
    """Per-pose errors and NEES, with the matched stamps."""

    stamps_ns: np.ndarray
    position_error_m: np.ndarray  # (N, 3) estimate - aligned reference, world axes
    yaw_error_rad: np.ndarray     # (N,)
    position: np.ndarray          # (N,) NEES, 3 dof
    yaw: np.ndarray               # (N,) NEES, 1 dof

    def summary(self):
        """JSON-ready means, medians and the share inside the 95 % chi-square bound."""
        return {'nees_poses': len(self.position),
                'nees_position_mean': float(np.mean(self.position)),
                'nees_position_median': float(np.median(self.position)),
                'nees_position_in_95pct': float(np.mean(self.position <= 7.815)),
                'nees_yaw_mean': float(np.mean(self.yaw)),
                'nees_yaw_median': float(np.median(self.yaw)),
                'nees_yaw_in_95pct': float(np.mean(self.yaw <= 3.841))}


def first_pose_alignment(T_est0, T_ref0):
    """Return T (4x4) taking the reference into the estimate's frame by position and yaw."""
    T = np.eye(4)
    T[:3, :3] = yaw_rotation(yaw_of(T_est0[:3, :3] @ T_ref0[:3, :3].T))
    T[:3, 3] = T_est0[:3, 3] - T[:3, :3] @ T_ref0[:3, 3]
    return T


def nees(est, covariances_ros, ref, max_difference_ns):
    """
    NEES of ``est`` (a Trajectory) with per-pose 6x6 covariances against ``ref``.

    ``covariances_ros``: (N, 6, 6) in ROS order (x, y, z, roll, pitch, yaw), world axes, as
    nav_msgs/Odometry carries them. Poses are matched by time as for the ATE.
    """
    est_m, ref_m = associate(est, ref, max_difference_ns)
    index = np.searchsorted(est.stamps_ns, est_m.stamps_ns)
    cov = np.asarray(covariances_ros, float)[index]
    T_align = first_pose_alignment(est_m.poses[0], ref_m.poses[0])
    ref_poses = T_align @ ref_m.poses
    e_p = est_m.poses[:, :3, 3] - ref_poses[:, :3, 3]
    position = np.einsum('ni,ni->n', e_p, np.linalg.solve(cov[:, :3, :3], e_p[..., None])[..., 0])
    # the world-frame rotation error (left perturbation, as the covariance is in world axes)
    e_yaw = np.array([so3_log(R_e @ R_r.T)[2] for R_e, R_r in
                      zip(est_m.poses[:, :3, :3], ref_poses[:, :3, :3], strict=True)])
    yaw = e_yaw ** 2 / cov[:, 5, 5]
    return NeesResult(np.asarray(est_m.stamps_ns), e_p, e_yaw, position, yaw)
