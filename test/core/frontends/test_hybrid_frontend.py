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
The hybrid front end: tracks and the demo network on the same frames, each its own factor.

The network runs on consecutive frames and its motions are chained from the keyframe; where
the tracks find nothing the network's pose is the front end's result; the smoother weighs the
two poses by their covariances.
"""

import itertools

from brightvo_core.backend.initialisation import InitialState
from brightvo_core.backend.smoother import SlidingWindowSmoother
from brightvo_core.config import BrightVOConfig, NetworkConfig
from brightvo_core.frontends import build_frontend
from brightvo_core.frontends.network import load_network_frontend
from brightvo_core.geometry import make_transform
from brightvo_core.types import CameraIntrinsics, EstimatorStatus, ImageFrame, RelativePose
import cv2
import numpy as np
import pytest

CAMERA = CameraIntrinsics(620, 188, 230.0, 230.0, 310.0, 94.0)
MS = 1_000_000


def textured_frames(n):
    rng = np.random.default_rng(4)
    texture = cv2.GaussianBlur(rng.integers(0, 255, (188, 700), dtype=np.uint8), (0, 0), 2)
    return [ImageFrame(i * 100 * MS, np.ascontiguousarray(texture[:, 3 * i:3 * i + 620]))
            for i in range(n)]


def noise_frames(n):
    rng = np.random.default_rng(5)
    return [ImageFrame(i * 100 * MS, np.clip(rng.normal(20, 10, (188, 620)), 0, 255)
                       .astype(np.uint8)) for i in range(n)]


@pytest.fixture(scope='module')
def network():
    return load_network_frontend(NetworkConfig())


def network_of(hybrid, relative):
    """Return the network's pose of the last pair: its own factor, or the result it carried."""
    return hybrid.network_pose() or relative


def test_the_network_is_chained_from_the_keyframe(network):
    frames = textured_frames(8)
    hybrid = build_frontend('hybrid', CAMERA, network=network)
    plain = build_frontend('brightvo', CAMERA, network=load_network_frontend(NetworkConfig()))
    f = frames
    first = network_of(hybrid, hybrid.estimate(f[0], f[1]))
    step_01 = plain.estimate(f[0], f[1])
    np.testing.assert_allclose(first.T_cprev_ccur, step_01.T_cprev_ccur, atol=1e-6)
    # f[0] stays the keyframe: its motion to f[2] is the network's two steps composed
    second = network_of(hybrid, hybrid.estimate(f[0], f[2]))
    step_12 = plain.estimate(f[1], f[2])
    assert (second.t_prev_ns, second.t_cur_ns) == (f[0].t_ns, f[2].t_ns)
    np.testing.assert_allclose(second.T_cprev_ccur,
                               step_01.T_cprev_ccur @ step_12.T_cprev_ccur, atol=1e-6)
    assert np.all(np.diag(second.covariance_rot_trans)
                  > np.diag(step_12.covariance_rot_trans))
    assert first.learned and second.learned  # chained, still the network's
    # a new keyframe at f[2]: the chain starts again from it
    third = network_of(hybrid, hybrid.estimate(f[2], f[3]))
    np.testing.assert_allclose(third.T_cprev_ccur, plain.estimate(f[2], f[3]).T_cprev_ccur,
                               atol=1e-6)
    # frames it never saw (a restart): the pair itself, not a chain through them
    fourth = network_of(hybrid, hybrid.estimate(f[5], f[7]))
    np.testing.assert_allclose(fourth.T_cprev_ccur, plain.estimate(f[5], f[7]).T_cprev_ccur,
                               atol=1e-6)


def test_where_the_tracks_find_nothing_the_network_carries(network):
    frames = noise_frames(4)
    hybrid = build_frontend('hybrid', CAMERA, network=network)
    carried = [hybrid.estimate(a, b) for a, b in itertools.pairwise(frames)]
    assert all(r is not None and r.metric and r.learned for r in carried)
    assert hybrid.network_pose() is None  # never the same measurement twice
    assert hybrid.counters['frames the network carried'] == 3
    assert hybrid.metric and not hybrid.stereo


def test_the_hybrid_landmark_window_is_blind_in_headlight_only_frames(network):
    """Where the tracks are the only visual measurement their window sees every frame."""
    hybrid = build_frontend('hybrid', CAMERA, network=network)
    tracks = build_frontend('tracks', CAMERA)
    assert hybrid.landmark_window(np.eye(4)).config.max_darkness == 1.0
    assert tracks.landmark_window(np.eye(4)).config.max_darkness == np.inf
    assert hybrid.geometric.window.config.max_darkness == 1.0  # the one its tracks feed


def test_the_smoother_weighs_both_poses_by_their_covariance():
    config = BrightVOConfig()
    smoother = SlidingWindowSmoother(config)
    smoother.initialise(0, InitialState(np.eye(3), np.zeros(3), np.zeros(3), np.zeros(3), False,
                                        0.01, 0.1, 0.01))
    T_body_cam = np.asarray(config.extrinsics.T_body_cam)

    def forward(metres, sigma_m):
        # the camera's motion of a body moving straight ahead (body x) by ``metres``
        T_body = make_transform(np.eye(3), [metres, 0.0, 0.0])
        T_cam = np.linalg.inv(T_body_cam) @ T_body @ T_body_cam
        return RelativePose(0, 100 * MS, T_cam, np.diag([1e-6] * 3 + [sigma_m ** 2] * 3))

    smoother.add_keyframe(100 * MS, relative_pose=forward(1.0, 0.1),
                          network_pose=forward(2.0, 0.2))
    state = smoother.estimate(EstimatorStatus.TRACKING)
    # inverse-variance weighting: (1 / 0.01 + 2 / 0.04) / (1 / 0.01 + 1 / 0.04) = 1.2 m
    assert state.T_world_body[0, 3] == pytest.approx(1.2, abs=0.01)


def test_one_camera_without_imu_takes_the_scale_from_the_network():
    """``tracks --mono`` has no scale without IMU; hybrid's network gives one (the VO pass)."""
    import dataclasses
    from pathlib import Path

    from brightvo_core import runner
    from brightvo_core.config import load_config
    from brightvo_core.errors import EstimatorError

    root = Path(__file__).resolve().parents[3]
    bag = root / 'bags' / 'sim_day.mcap'
    config = runner.bag_extrinsics(bag, load_config(root / 'config' / 'sim.yaml'))
    config = dataclasses.replace(config, backend=dataclasses.replace(config.backend, mode='vo'))
    with pytest.raises(EstimatorError, match='direction only'):
        runner.run_pass(bag, config, runner.make_frontend('tracks', bag, config, mono=True))
    result = runner.run_pass(bag, config, runner.make_frontend('hybrid', bag, config, mono=True))
    metrics = runner.metrics_against(result.states, result.ground_truth, config)
    # measured: 199 of 200 frames, 5.4 m over the 132 m drive (the network alone: 5.2 m)
    assert len(result.states) >= 195 and metrics['ate_rmse_m'] < 8.0, metrics


def test_one_camera_started_while_driving_holds_the_scale_with_the_network(tmp_path):
    """
    The day bag cut 6 s in (cruising, then speeding up): no alignment wait, and on track.

    Measured: the first pose 0.1 s after the cut, 0.20 m ATE over the rest (``tracks``
    alone: 5.2 m, its alignment 3.1 s in; README, one camera on a car).
    """
    from pathlib import Path

    from brightvo_core import runner
    from brightvo_core.config import load_config
    from brightvo_core.datasets.rosbag import write_from

    root = Path(__file__).resolve().parents[3]
    bag = write_from(root / 'bags' / 'sim_day.mcap', tmp_path / 'cruise.mcap', 6.0)
    config = runner.bag_extrinsics(bag, load_config(root / 'config' / 'sim.yaml'))
    result = runner.run_pass(bag, config, runner.make_frontend('hybrid', bag, config, mono=True))
    assert result.states[0].t_ns - result.ground_truth[0].t_ns < 0.5e9
    metrics = runner.metrics_against(result.states, result.ground_truth, config, odom=True)
    assert metrics['ate_rmse_m'] < 0.6, metrics
