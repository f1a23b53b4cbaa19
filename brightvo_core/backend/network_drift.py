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
The position error a learned front end's correlated errors add: a consider covariance.

The network errs in length for seconds at a time. On six 60 s midnight drives (seeds
400-405, the demo checkpoint, pairs at 10 Hz) its forward error correlates with the next
pair's by 0.83, with the one 20 pairs on by 0.44 and 40 on by 0.21 (about exp(-t / 2.5 s));
summed over 100 pairs its square is 12 times the summed variances it predicts (4 over 20
pairs, 0.3 for one pair: one pair's variance is generous, a run's is not). The smoother
takes each pair as an independent factor, so where the network carries the position alone
(midnight, with or without tracks) its marginal shrinks as if those errors averaged out:
the published position NEES of network + IMU was 7-230 on those drives.

So beside the smoother this keeps the covariance such an error adds to the position: per
keyframe the network carries, an error along its translation of ``sigmas`` times the
translation's own along-track sigma, and beside it an independent one in height of
``vertical`` times that. Fused with the IMU a length error shows in height too: a speed the
IMU does not feel is explained by a tilt (which reads as a forward acceleration), and the
tilt takes the position up or down; with the along-track term alone the height's NEES stayed
at 6-15 on seeds 400-402 while the horizontal one was 0.3-0.9. The two unit errors u are
first-order Gauss-Markov processes over keyframes (correlation exp(-dt / ``time_s``)). With
e the position error they add and L(k) the 3x2 map of keyframe k:

    e(k) = e(k-1) + L(k) u(k),  u(k) = phi u(k-1) + w,  Var(u) = I,  phi = exp(-dt / time_s)

and the recursion keeps Var(e) and Cov(e, u). The error is not estimated: as a state the IMU
took its own accelerometer bias for it (backend.network_scale), so it is only considered
(Schmidt): added to the published position covariance, never fed back to the estimate.
"""

import math

import numpy as np

_MIN_LENGTH_M = 1e-3  # a pair this short has no direction: the car stands, nothing drifts


class NetworkDrift:
    """The consider covariance of a learned front end's correlated error (world axes)."""

    def __init__(self, sigmas, time_s, vertical=0.0):
        """
        ``sigmas``: the error per keyframe in along-track sigmas; ``time_s``: its correlation.

        ``vertical``: the share of it that shows as height (an independent error of that
        many times the along-track one, along gravity).
        """
        self.sigmas = float(sigmas)
        self.time_s = float(time_s)
        self.vertical = float(vertical)
        self.covariance = np.zeros((3, 3))  # of the position error it added, world axes
        # Cov(e, u): the error so far with the current unit errors (along-track, height)
        self._cross = np.zeros((3, 2))

    def advance(self, dt_s, R_world_cam=None, relative_pose=None):
        """
        Move on by one keyframe ``dt_s`` after the last one.

        ``relative_pose``: the learned pose that carried this keyframe's position (a
        RelativePose, camera axes, covariance [rotation, translation]), with the world
        rotation of its camera ``R_world_cam``; None where something else carried it.
        """
        self._cross *= math.exp(-max(dt_s, 0.0) / self.time_s)
        if relative_pose is None:
            return
        L = self._step(R_world_cam, relative_pose)
        self.covariance += L @ self._cross.T + self._cross @ L.T + L @ L.T
        self._cross += L

    def _step(self, R_world_cam, relative_pose):
        """Return L (3x2): the position error per unit error, along-track and in height."""
        t = relative_pose.T_cprev_ccur[:3, 3]
        length = float(np.linalg.norm(t))
        if length < _MIN_LENGTH_M:
            return np.zeros((3, 2))
        along = t / length
        variance = float(along @ relative_pose.covariance_rot_trans[3:, 3:] @ along)
        size = self.sigmas * math.sqrt(max(variance, 0.0))
        return size * np.column_stack([R_world_cam @ along, [0.0, 0.0, self.vertical]])

    def reset(self):
        """Forget what it added (a new world frame: odom carries the old error on)."""
        self.covariance = np.zeros((3, 3))
        self._cross = np.zeros((3, 2))
