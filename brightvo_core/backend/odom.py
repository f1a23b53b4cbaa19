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
The continuous odom pose (REP 105) and its covariance.

The smoother's solution jumps when the window corrects the past; odom must not. So position
and heading are chained from the increment X(k-1) -> X(k) of each newest solution, while roll
and pitch are the solution's own (gravity keeps them right; chaining them let tilt errors
random-walk into height drift: 1.6 m on a 60 s drive against the solution's 0.3 m).

The covariance is the estimate's plus the odom pose's offset from it: the truth is most likely
near the estimate, and the odom pose has wandered off it by the offset. That holds for the
position (NEES 3.9-5.3 on the 60 s drives). For the heading it is too cautious (yaw NEES 0.3):
the odom heading, which never takes the window's corrections, was a third closer to the truth
than the estimate's. Its variance is instead carried along the chain, each step adding the
variance of the increment's turn from the smoother's joint marginal of the two keyframes (a
random walk: heading errors of successive increments are nearly independent, unlike position
ones, which the velocity error ties together - a chained position variance gave NEES 117).

Nearly, not quite: the gyro bias error is common to successive increments. In the smoother's
marginals an increment's turn error follows its bias error almost fully (0.9-1.0 of the bias
times the interval, 60 s drives), and over 60 s the heading error grew steadily, the same by
day and night (the IMU's, not the camera's). So the part of each turn error that the bias
explains is taken as correlated with that of the increments before, decaying over the
smoother's lag (each window's bias is mostly its own measurements'): a Gauss-Markov cross
term. Mean yaw NEES over the 60 s drives, random walk -> with the cross term (session 24):
seeds 1-8, one camera day / dusk / night 10.9 / 9.9 / 10.1 -> 4.4 / 4.0 / 4.0, stereo 6.9
/ 8.9 / 7.0 -> 3.1 / 3.9 / 3.0; the worst drive (seed 5, one camera by day) 35 -> 14.
"""
import math

from brightvo_core.geometry import (
    invert_transform,
    make_transform,
    rotate_pose_covariance,
    yaw_of,
    yaw_rotation,
)
import numpy as np

_E_Z = np.array([0.0, 0.0, 1.0])
_YAW = 5  # in ROS pose order


def _turn(R_world_body):
    """Return the row mapping a pose error (GTSAM body tangent, [rot, trans]) to its heading."""
    row = np.zeros(6)
    row[:3] = _E_Z @ R_world_body  # a body rotation error, seen about the world's vertical
    return row


class OdomChain:
    """T_odom_body of the newest keyframe, its heading variance and its covariance."""

    def __init__(self, bias_correlation_s):
        """``bias_correlation_s``: over how long the bias errors of the increments correlate."""
        self.T_odom_body = None
        self._yaw_var = 0.0
        self._tau_s = bias_correlation_s
        self._bias_turns = 0.0  # the bias-explained turn errors so far, decayed (_bias_cross)
        self._base = None  # (T_odom_world at the last initialise, odom covariance then)
        self._last_cov = None  # of the newest keyframe's odom pose (ROS order)

    def advance(self, T_prev, T_new, joint_cov, dt_s=0.0):
        """
        Move by the increment T_prev -> T_new of one solution (world axes of that solution).

        ``joint_cov``: joint covariance of the two poses in GTSAM's body tangent, the previous
        pose first, then the new state's IMU bias (18x18; 12x12 where the bias is not known).
        ``dt_s``: the increment's interval. The first call starts the chain at ``T_new``.
        """
        if self.T_odom_body is None:
            self.T_odom_body = np.array(T_new, float)
            return
        odom = self.T_odom_body
        # the heading that takes this solution's previous pose onto the odom pose
        R_yaw = yaw_rotation(yaw_of(odom[:3, :3] @ T_prev[:3, :3].T))
        self.T_odom_body = make_transform(R_yaw @ T_new[:3, :3],
                                          odom[:3, 3] + R_yaw @ (T_new[:3, 3] - T_prev[:3, 3]))
        j = np.concatenate([-_turn(T_prev[:3, :3]), _turn(T_new[:3, :3])])
        self._yaw_var += float(j @ joint_cov[:12, :12] @ j)
        self._yaw_var += self._bias_cross(j, joint_cov, T_new[:3, :3], dt_s)

    def _bias_cross(self, j, joint_cov, R_world_body, dt_s):
        """
        Return what the shared bias adds to the chain's variance (twice a covariance).

        That is twice this turn's covariance with the earlier turns through the bias. The
        part of the turn error that the gyro bias about the vertical explains (its regression
        on that bias, in sigmas of it) is correlated with the earlier parts by
        exp(-dt / bias_correlation_s); its own variance is already in the turn's.
        """
        decay = math.exp(-dt_s / self._tau_s) if self._tau_s > 0 else 0.0
        explained = 0.0
        if joint_cov.shape[0] == 18:
            u = np.concatenate([np.zeros(3), R_world_body.T @ _E_Z])  # [accel, gyro] bias
            bias_var = float(u @ joint_cov[12:, 12:] @ u)
            if bias_var > 0:
                explained = float(j @ joint_cov[:12, 12:] @ u) / math.sqrt(bias_var)
        earlier = self._bias_turns * decay
        self._bias_turns = earlier + explained
        return 2.0 * explained * earlier

    def rebase(self, T_world_body):
        """Note a new world frame (an initialise): odom goes on with the error it had then."""
        carried = np.zeros((6, 6)) if self._last_cov is None else self._last_cov
        self._bias_turns = 0.0  # a new start: its bias error is its own
        self._base = (self.T_odom_body @ invert_transform(T_world_body), carried)

    def reached(self, T_key, T, cov_rel):
        """
        Return (T_odom_body, heading variance) of a pose T reached from keyframe pose T_key.

        ``cov_rel``: the covariance of the motion T_key -> T in T's body tangent.
        """
        row = _turn(T[:3, :3])
        return (self.T_odom_body @ invert_transform(T_key) @ T,
                self._yaw_var + float(row @ cov_rel @ row))

    def keyframe_covariance(self, T_world_body, pose_cov_ros):
        """Return (and keep, for a later rebase) the newest keyframe's odom covariance."""
        self._last_cov = self.covariance(T_world_body, pose_cov_ros)
        return self._last_cov

    def covariance(self, T_world_body, pose_cov_ros, T_odom_body=None, yaw_var=None):
        """
        Return the covariance of an odom pose (ROS order, odom axes); default the keyframe's.

        The estimate's (``pose_cov_ros``, world axes) turned into odom axes, plus the offset of
        the odom pose from the estimate, plus what was carried over the last initialise; then
        the heading's variance set to the chain's, its correlations kept.
        """
        T_odom_body = self.T_odom_body if T_odom_body is None else T_odom_body
        yaw_var = self._yaw_var if yaw_var is None else yaw_var
        T_odom_world, carried = self._base
        expected = T_odom_world @ T_world_body
        offset = np.zeros(6)
        offset[:3] = T_odom_body[:3, 3] - expected[:3, 3]
        offset[_YAW] = yaw_of(T_odom_body[:3, :3] @ expected[:3, :3].T)
        cov = (rotate_pose_covariance(T_odom_body[:3, :3] @ T_world_body[:3, :3].T,
                                      pose_cov_ros) + np.outer(offset, offset) + carried)
        # scale the heading's row and column: the variance becomes the chain's (a congruence,
        # so the matrix stays positive definite)
        scale = np.ones(6)
        scale[_YAW] = np.sqrt(max(yaw_var, 1e-12) / max(cov[_YAW, _YAW], 1e-12))
        return cov * np.outer(scale, scale)
