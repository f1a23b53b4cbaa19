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
The learned front end's translation scale as a state of the window.

A network's relative pose errs in its translation's length by an amount that changes
slowly: at midnight (seed 400) the fused trajectory's distance over 5 s windows ran
0.68-1.51 times the true one. Pair by pair those errors are not independent, so between
factors that treat them so let the network outvote the IMU and publish a covariance far too
small (midnight `hybrid` position NEES 232). Here each keyframe k gets a scalar S(k): the true body
translation over X(k-1) -> X(k) is read as (1 + s) times the network's (what the camera's
translation contributes to it), and s follows a first-order Gauss-Markov process
(stationary sigma, correlation time). A stereo rig's landmarks, metric on their own, tell
s, and so does the IMU where the car turns (the centripetal acceleration is speed times yaw
rate) or changes speed; in a straight constant acceleration a scale reads like an
accelerometer bias, and only the landmarks can tell them apart (the smoother decides which
teach it).
"""

import gtsam
from gtsam.symbol_shorthand import S
import numpy as np

_STEP = 1e-6  # of s, for the error's derivative in s (the pose's are GTSAM's own)


def process_factor(k, dt_s, sigma, time_s):
    """Return the Gauss-Markov factor S(k-1) -> S(k): s_k = a s_(k-1) + w, a = exp(-dt/tau)."""
    a = float(np.exp(-max(dt_s, 0.0) / time_s))
    step_sigma = sigma * np.sqrt(max(1.0 - a * a, 1e-12))

    def error(this, values, jacobians):
        previous, current = (values.atVector(key)[0] for key in this.keys())
        if jacobians is not None:
            jacobians[0] = np.array([[-a]])
            jacobians[1] = np.array([[1.0]])
        return np.array([current - a * previous])

    return gtsam.CustomFactor(gtsam.noiseModel.Isotropic.Sigma(1, step_sigma),
                              [S(k - 1), S(k)], error)


def prior_factor(k, value, sigma):
    """Return a prior on S(k): a new window's (its stationary sigma), or a hold (a tiny one)."""
    return gtsam.PriorFactorVector(S(k), np.array([value], float),
                                   gtsam.noiseModel.Isotropic.Sigma(1, sigma))


def scaled_between(key_from, key_to, k, T_body, along_body, pose_noise):
    """
    Return the factor X(k-1) -> X(k) of a learned body motion, its translation times 1 + s.

    ``T_body``: the measured body motion; ``along_body``: what one unit of s adds to its
    translation (the camera's measured translation turned into the body frame). The
    measurement at s is T_body with translation t + s * along_body; the error and the
    poses' Jacobians are those of GTSAM's BetweenFactorPose3 at that measurement.
    """
    T_body = np.asarray(T_body, float)
    along = np.asarray(along_body, float)
    unit = gtsam.noiseModel.Unit.Create(6)

    def measured(s):
        T = T_body.copy()
        T[:3, 3] += s * along
        return gtsam.BetweenFactorPose3(key_from, key_to, gtsam.Pose3(T), unit)

    def error(this, values, jacobians):
        s = values.atVector(S(k))[0]
        factor = measured(s)
        if jacobians is None:
            return factor.unwhitenedError(values)
        A, b = factor.linearize(values).jacobian()  # unit noise: b is minus the error
        e = -b
        jacobians[0], jacobians[1] = A[:, :6], A[:, 6:]
        step = measured(s + _STEP).unwhitenedError(values)
        jacobians[2] = ((step - e) / _STEP).reshape(6, 1)
        return e

    return gtsam.CustomFactor(pose_noise, [key_from, key_to, S(k)], error)
