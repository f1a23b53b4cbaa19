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

"""The learned front end's scale as a state of the window (backend.network_scale)."""

import dataclasses

from brightvo_core.backend import network_scale
from brightvo_core.backend.landmarks import LandmarkWindow
from brightvo_core.config import BrightVOConfig, ConfigError
from brightvo_core.geometry import make_transform, so3_exp
import gtsam
from gtsam.symbol_shorthand import S, X
import numpy as np
import pytest
from simulated_drive import learned_drive, NoisyTruthFrontend, position_error_and_nees


def _values(s):
    values = gtsam.Values()
    values.insert(X(0), gtsam.Pose3(make_transform(so3_exp([0.1, -0.2, 0.05]), [1, 2, 0])))
    values.insert(X(1), gtsam.Pose3(make_transform(so3_exp([0.12, -0.18, 0.3]), [3, 2.5, 0.1])))
    values.insert(S(1), np.array([s]))
    return values


def _numerical_jacobians(factor, values, step=1e-6):
    """Central differences of the unwhitened error in each key's tangent."""
    blocks = []
    for key, dim in ((X(0), 6), (X(1), 6), (S(1), 1)):
        columns = []
        for i in range(dim):
            delta = np.zeros(dim)
            delta[i] = step
            moved = [gtsam.VectorValues(), gtsam.VectorValues()]
            for sign, vv in zip((1, -1), moved, strict=True):
                vv.insert(key, sign * delta)
            plus, minus = (factor.unwhitenedError(values.retract(vv)) for vv in moved)
            columns.append((plus - minus) / (2 * step))
        blocks.append(np.stack(columns, axis=1))
    return blocks


def test_the_scaled_factors_jacobians_match_its_error():
    T_body = make_transform(so3_exp([0.01, 0.02, 0.24]), [2.1, 0.4, 0.05])
    along = np.array([1.9, 0.3, 0.0])
    unit = gtsam.noiseModel.Unit.Create(6)
    factor = network_scale.scaled_between(X(0), X(1), 1, T_body, along, unit)
    values = _values(0.15)
    A, b = factor.linearize(values).jacobian()
    analytic = np.split(A, [6, 12], axis=1)
    for got, want in zip(analytic, _numerical_jacobians(factor, values), strict=True):
        np.testing.assert_allclose(got, want, atol=1e-5)
    np.testing.assert_allclose(-b, factor.unwhitenedError(values))
    # at s the measurement is T_body with s * along added to its translation
    T_s = T_body.copy()
    T_s[:3, 3] += 0.15 * along
    plain = gtsam.BetweenFactorPose3(X(0), X(1), gtsam.Pose3(T_s), unit)
    np.testing.assert_allclose(factor.unwhitenedError(values), plain.unwhitenedError(values),
                               atol=1e-12)


def test_the_scale_process_decays_towards_none():
    sigma, tau, dt = 0.1, 10.0, 0.5
    factor = network_scale.process_factor(3, dt, sigma, tau)
    values = gtsam.Values()
    values.insert(S(2), np.array([0.2]))
    values.insert(S(3), np.array([0.2 * np.exp(-dt / tau)]))
    assert factor.error(values) == pytest.approx(0.0, abs=1e-12)
    # one step's sigma keeps the stationary variance: sigma^2 = a^2 sigma^2 + q^2
    a = np.exp(-dt / tau)
    values.update(S(3), np.array([0.2 * a + sigma * np.sqrt(1 - a * a)]))
    assert factor.error(values) == pytest.approx(0.5, rel=1e-9)  # one sigma: error 1/2


def test_a_negative_scale_sigma_is_refused():
    config = BrightVOConfig()
    bad = dataclasses.replace(config, backend=dataclasses.replace(config.backend,
                                                                  network_scale_sigma=-0.1))
    with pytest.raises(ConfigError, match='network_scale_sigma'):
        bad.validate()


def _short_network(sigma, seed, frontend_type=NoisyTruthFrontend):
    """
    Fuse a 30 s drive whose learned poses read 0.8 of the true translation with IMU.

    The network's drift term is off: these are the scale state's own figures.
    """
    backend = {'network_scale_sigma': sigma, 'network_scale_time_s': 100.0,
               'network_drift_sigmas': 0.0}
    return learned_drive(backend, seed, scale_error=-0.2, frontend_type=frontend_type)


def _run(sigma, seed):
    """Return the pipeline, position RMS error and mean NEES of ``_short_network``."""
    pipeline, drive, states = _short_network(sigma, seed)
    return (pipeline, *position_error_and_nees(states, drive))


@pytest.mark.parametrize('seed', [1, 2])
def test_the_window_learns_a_networks_scale_error_from_the_imu(seed):
    """
    Learn a network's steady 20 % short translation from the IMU over 30 s.

    Measured (seeds 1 / 2): the scale reached 1.23 / 1.23 of the measured translation (the
    truth: 1.25), the position error 13.9 -> 4.1 / 7.4 -> 2.3 m and its NEES 3090 -> 47 /
    2523 -> 13: without the state every pose believes the network's short steps.
    """
    plain, plain_rms, plain_nees = _run(0.0, seed)
    scaled, scaled_rms, scaled_nees = _run(0.1, seed)
    assert plain.smoother.network_scale is None
    assert 1.1 < scaled.smoother.network_scale < 1.4
    assert scaled_rms < 0.5 * plain_rms, (scaled_rms, plain_rms)
    assert scaled_nees < 0.1 * plain_nees, (scaled_nees, plain_nees)


class _DarkTracks(NoisyTruthFrontend):
    """The learned poses of NoisyTruthFrontend beside feature tracks that never see a thing."""

    def landmark_window(self, T_body_cam):
        return LandmarkWindow(np.array([[300.0, 0, 320], [0, 300.0, 240], [0, 0, 1]]),
                              T_body_cam)

    def tracks(self):
        return None


def test_where_tracks_see_nothing_the_scale_holds():
    """Midnight: the IMU alone mistook its bias for the scale, so the scale holds (smoother)."""
    pipeline, _, _ = _short_network(0.1, 1, _DarkTracks)
    # free, the same drive's scale reached 1.23 (the test above)
    assert pipeline.smoother.network_scale == pytest.approx(1.0, abs=0.01)
