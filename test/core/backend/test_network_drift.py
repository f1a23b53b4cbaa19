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

"""The consider covariance of a learned front end's correlated errors (backend.network_drift)."""

import dataclasses
import math

from brightvo_core.backend.network_drift import NetworkDrift
from brightvo_core.config import BrightVOConfig, ConfigError
from brightvo_core.geometry import make_transform, so3_exp
from brightvo_core.types import RelativePose
import numpy as np
import pytest
from simulated_drive import learned_drive, position_error_and_nees


def _pose(t, sigma_along, sigma_across=0.5):
    """Return a learned pose translating by ``t`` (camera axes), along-track sigma as given."""
    t = np.asarray(t, float)
    along = t / np.linalg.norm(t)
    cov = np.eye(6) * 1e-6
    cov[3:, 3:] = sigma_across ** 2 * (np.eye(3) - np.outer(along, along)) \
        + sigma_along ** 2 * np.outer(along, along)
    return RelativePose(0, 1, make_transform(np.eye(3), t), cov, learned=True)


def test_the_recursion_is_the_sum_over_correlated_steps():
    """
    Var(sum_k L_k u_k), Cov(u_k, u_l) = phi^|t_k - t_l| I, against the sum written out.

    L_k's columns: the along-track error and, independent of it, the height share.
    """
    rng = np.random.default_rng(3)
    sigmas, tau, vertical = 0.7, 2.0, 0.4
    drift = NetworkDrift(sigmas, tau, vertical)
    steps, times, t = [], [], 0.0
    for k in range(25):
        dt = rng.uniform(0.05, 0.3)
        t += dt
        R = so3_exp(rng.normal(0, 0.5, 3))
        carried = k % 7 != 3  # some keyframes carried by something else
        pose = _pose(rng.normal(0, 1, 3), rng.uniform(0.05, 0.4)) if carried else None
        drift.advance(dt, R, pose)
        if carried:
            t_cam = pose.T_cprev_ccur[:3, 3]
            along = t_cam / np.linalg.norm(t_cam)
            sigma = math.sqrt(along @ pose.covariance_rot_trans[3:, 3:] @ along)
            steps.append(sigmas * sigma * np.column_stack([R @ along, [0, 0, vertical]]))
            times.append(t)
    want = sum(a @ b.T * math.exp(-abs(ta - tb) / tau)
               for a, ta in zip(steps, times, strict=True)
               for b, tb in zip(steps, times, strict=True))
    np.testing.assert_allclose(drift.covariance, want, rtol=1e-10, atol=1e-14)


def test_a_long_correlation_adds_up_lengths_a_short_one_roots():
    """N steps of sigma along x: (N sigma)^2 when fully correlated, N sigma^2 when not."""
    n, sigma = 50, 0.1
    steady, white = NetworkDrift(1.0, 1e9), NetworkDrift(1.0, 1e-9)
    for _ in range(n):
        for drift in (steady, white):
            drift.advance(0.1, np.eye(3), _pose([0, 0, 1.0], sigma))
    assert steady.covariance[2, 2] == pytest.approx((n * sigma) ** 2)
    assert white.covariance[2, 2] == pytest.approx(n * sigma ** 2)
    # only along the translation
    assert abs(steady.covariance[0, 0]) + abs(steady.covariance[1, 1]) < 1e-20
    # the height share: its own process, beside the along-track one
    level = NetworkDrift(1.0, 1e9, vertical=0.5)
    for _ in range(n):
        level.advance(0.1, np.eye(3), _pose([1.0, 0, 0], sigma))
    np.testing.assert_allclose(level.covariance, np.diag([1.0, 0, 0.25]) * (n * sigma) ** 2)


def test_standing_and_reset_add_nothing():
    drift = NetworkDrift(1.0, 4.0)
    drift.advance(0.1, np.eye(3), _pose([0, 0, 1e-5], 0.3))  # no direction: the car stands
    assert not drift.covariance.any()
    drift.advance(0.1, np.eye(3), _pose([0, 0, 1.0], 0.3))
    assert drift.covariance[2, 2] > 0
    drift.reset()
    assert not drift.covariance.any()


def test_the_drift_sigmas_must_not_be_negative():
    config = BrightVOConfig()
    bad = dataclasses.replace(config.backend, network_drift_sigmas=-1.0)
    with pytest.raises(ConfigError, match='network_drift_sigmas'):
        bad.validate()


def _wandering_network(sigmas, seed):
    """
    Fuse a 30 s drive whose learned poses' scale wanders (unknown to their covariance).

    Returns the position errors' RMS, the mean position NEES, and the states.
    """
    backend = {'network_drift_sigmas': sigmas, 'network_drift_time_s': 4.0}
    _, drive, states = learned_drive(backend, seed, scale_walk_per_sqrt_s=0.05)
    return (*position_error_and_nees(states, drive), states)


@pytest.mark.parametrize('seed', [1, 2])
def test_a_wandering_networks_drift_makes_the_covariance_honest(seed):
    """
    The published position covariance grows with the network's correlated error.

    The estimate itself is the same to the bit; only the covariance changes. Measured (seeds
    1 / 2 / 3, 6.3 / 2.3 / 5.2 m RMS error): mean position NEES 540 / 250 / 398 without the
    term, 19.1 / 1.0 / 9.0 with it at 2 sigmas (30.3 / 3.1 / 16.6 at 1).
    """
    plain_rms, plain_nees, plain = _wandering_network(0.0, seed)
    rms, drift_nees, states = _wandering_network(2.0, seed)
    assert rms == plain_rms
    assert plain_nees > 9.0, plain_nees  # the case for the term: over-confident without it
    assert drift_nees < 0.1 * plain_nees, (drift_nees, plain_nees)
    last = max(states)
    grown = states[last].pose_covariance_ros[:3, :3] - plain[last].pose_covariance_ros[:3, :3]
    assert np.linalg.eigvalsh(grown).min() > -1e-12
