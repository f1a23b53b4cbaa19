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

"""The visual-inertial alignment of a moving single-camera start, on synthetic and sim data."""

import dataclasses
from pathlib import Path

from brightvo_core.backend.inertial_alignment import _structure, AlignmentFrame, InertialAligner
from brightvo_core.backend.initialisation import start_jacobian
from brightvo_core.backend.landmarks import LandmarkWindow
from brightvo_core.config import BackendConfig, ImuConfig
from brightvo_core.geometry import make_transform
from brightvo_core.imu.buffer import ImuSegment
from brightvo_core.imu.preintegration import preintegration_params
from brightvo_core.tracking import TrackedFrame
from brightvo_core.types import ImuSample
import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[3]
K = np.array([[300.0, 0, 320], [0, 300.0, 240], [0, 0, 1]])
R_BODY_CAM = np.array([[0.0, 0, 1], [-1, 0, 0], [0, -1, 0]])  # camera z along body x
T_BODY_CAM = make_transform(R_BODY_CAM, [1.0, 0.0, 1.5])
GRAVITY = np.array([0.0, 0.0, -9.81])


def drive(speed0, accel, yaw_rate, duration_s=3.0, dt=0.001):
    """Flat drive: speed0 + accel t along a heading turning at yaw_rate; dense samples."""
    t = np.arange(0.0, duration_s + dt / 2, dt)
    speed, yaw = speed0 + accel * t, yaw_rate * t
    heading = np.column_stack([np.cos(yaw), np.sin(yaw), np.zeros_like(t)])
    velocity = speed[:, None] * heading
    position = np.concatenate([[np.zeros(3)], np.cumsum(
        0.5 * (velocity[1:] + velocity[:-1]) * dt, axis=0)])
    normal = np.column_stack([-np.sin(yaw), np.cos(yaw), np.zeros_like(t)])
    acceleration = accel * heading + (speed * yaw_rate)[:, None] * normal
    return t, position, velocity, yaw, acceleration


def R_z(yaw):
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])


def frames_of(speed0, accel, yaw_rate, seed=0, pixel_sigma=0.2):
    """Return AlignmentFrames at 10 Hz over 3 s (IMU at 200 Hz, tracks with pixel noise)."""
    rng = np.random.default_rng(seed)
    t, position, _, yaw, acceleration = drive(speed0, accel, yaw_rate)
    points = np.column_stack([rng.uniform(0, 70, 600), rng.choice([-1, 1], 600)
                              * rng.uniform(3, 20, 600), rng.uniform(-1.4, 6, 600)])
    imu = []
    for i in range(0, len(t), 5):  # 200 Hz
        R = R_z(yaw[i])
        imu.append(ImuSample(round(t[i] * 1e9),
                             np.array([0, 0, yaw_rate]) + rng.normal(0, 1e-3, 3),
                             R.T @ (acceleration[i] - GRAVITY) + rng.normal(0, 0.02, 3)))
    frames = []
    for i in range(0, len(t), 100):  # 10 Hz
        T_world_cam = make_transform(R_z(yaw[i]), position[i]) @ T_BODY_CAM
        p_cam = (points - T_world_cam[:3, 3]) @ T_world_cam[:3, :3]
        uv = p_cam[:, :2] / p_cam[:, 2:] * K[0, 0] + K[:2, 2]
        seen = (p_cam[:, 2] > 1) & (uv[:, 0] > 0) & (uv[:, 0] < 640) & (uv[:, 1] > 0) & (
            uv[:, 1] < 480)
        ids = np.flatnonzero(seen).astype(np.int64)
        uv = uv[seen] + rng.normal(0, pixel_sigma, (len(ids), 2))
        tracked = TrackedFrame(round(t[i] * 1e9), ids, uv, uv, np.full(len(ids), np.nan),
                               np.zeros(len(ids), int))
        segment = None
        if frames:
            t0 = frames[-1].t_ns
            segment = ImuSegment(t0, tracked.t_ns, tuple(s for s in imu
                                                         if t0 <= s.t_ns <= tracked.t_ns))
        frames.append(AlignmentFrame(tracked.t_ns, tracked, segment))
    return frames


def aligner(**backend):
    landmarks = LandmarkWindow(K, T_BODY_CAM)
    return InertialAligner(dataclasses.replace(BackendConfig(), **backend),
                           preintegration_params(ImuConfig(), np.eye(4)), landmarks, np.eye(4))


def test_structure_up_to_scale_matches_the_true_centres():
    frames = frames_of(8.0, 1.0, 0.2, pixel_sigma=0.1)
    _, position, _, yaw, _ = drive(8.0, 1.0, 0.2)
    rotations = [R_z(yaw[round(f.t_ns * 1e-6)]) for f in frames]
    rays = aligner()
    rays.frames = rays._used = frames
    structure = _structure(rays._observations(rotations), rotations, len(frames))
    assert structure is not None
    centres, _, tracks = structure
    truth = np.array([position[round(f.t_ns * 1e-6)] for f in frames])
    truth = truth + np.array([R @ T_BODY_CAM[:3, 3] for R in rotations])
    truth = (truth - truth[0]) / np.linalg.norm(truth[-1] - truth[0])
    assert len(tracks) >= 50
    np.testing.assert_allclose(centres, truth, atol=0.01)  # of the distance driven


@pytest.mark.parametrize('speed0, accel, yaw_rate', [(6.0, 1.5, 0.4), (5.0, -1.0, 0.3)])
def test_a_turning_start_gives_speed_and_gravity(speed0, accel, yaw_rate):
    # measured: 8.72 m/s against 9.00 after 2 s, and 3.00 against 3.00 braking
    frames = frames_of(speed0, accel, yaw_rate)
    alignment = aligner()
    init = None
    for frame in frames:
        alignment.add(frame)
        init = alignment.solve()
        if init is not None:
            break
    assert init is not None, alignment.last
    speed_true = speed0 + accel * frame.t_ns * 1e-9  # at the newest frame, where it starts
    assert np.linalg.norm(init.velocity_world_m_s) == pytest.approx(speed_true, rel=0.05)
    # the body's up, and a velocity forward in the body frame (as the car drives)
    np.testing.assert_allclose(init.R_world_body.T @ [0, 0, 1], [0, 0, 1], atol=0.01)
    forward = init.R_world_body.T @ init.velocity_world_m_s
    assert forward[0] > 0.99 * np.linalg.norm(forward)
    assert init.velocity_sigma_m_s <= 2 * BackendConfig().vi_align_max_velocity_sigma_m_s
    assert not init.still
    # the truth (level, driving along body x, no biases) within the start's joint covariance
    M = start_jacobian(init.R_world_body, init.velocity_world_m_s)
    up = init.R_world_body.T @ [0, 0, 1.0]
    du = np.array([0, 0, 1.0]) - up
    error = np.concatenate([[du @ np.cross(up, M[0, :3]), -du @ M[0, :3]],
                            [speed_true, 0, 0] - forward, -init.accel_bias_m_s2,
                            -init.gyro_bias_rad_s])
    nees = error @ np.linalg.solve(init.covariance, error)
    assert nees < 31.3  # chi-square, 11 degrees of freedom, 99.9 %


def test_a_steady_straight_cruise_is_not_taken():
    # constant velocity: any speed fits the rays with a matching scale, so no start
    frames = frames_of(8.0, 0.0, 0.0)
    alignment = aligner()
    taken = []
    for frame in frames:
        alignment.add(frame)
        taken.append(alignment.solve())
    assert all(init is None for init in taken)
    assert alignment.last is not None  # it tried, and said why not
    assert (alignment.last.velocity_sigma_m_s > BackendConfig().vi_align_max_velocity_sigma_m_s
            or alignment.last.rival_cost - alignment.last.cost < 10)


def test_single_camera_start_while_driving_on_the_day_bag(tmp_path):
    """
    6 s into the day drive the car cruises at 6.3 m/s, then speeds up to 11 m/s.

    One camera used to start at zero speed (+- 40 m/s) and ended 22 m off. Measured with
    the alignment and KLT started from the gyro's turn: the estimate begins 3.1 s after the
    cut at 6.28 m/s (true 6.33), 0.06 m ATE over its first 3 s, 5.2 m over the whole run
    (what follows a one-camera start is fragile: README, moving starts). Before the gyro's
    guess it began 8.1 s after the cut, past the stretch that later breaks it (0.69 m).
    Session 23: 2.6 s after the cut at 6.22 m/s, 0.13 m over the first 3 s; the whole run
    4.05 m with the start's separate sigmas, 3.58 m with its joint covariance (sigmas
    inflated 2x), 1.44 m inflated 1.5x.
    """
    from brightvo_core import runner
    from brightvo_core.config import load_config
    from brightvo_core.datasets.rosbag import write_from

    bag = write_from(ROOT / 'bags' / 'sim_day.mcap', tmp_path / 'cruise.mcap', 6.0)
    config = runner.bag_extrinsics(bag, load_config(ROOT / 'config' / 'sim.yaml'))
    result = runner.run_pass(bag, config, runner.make_frontend('tracks', bag, config, mono=True))
    assert result.counters['alignments'] == 1
    first = result.states[0]
    truth = {s.t_ns: s for s in result.ground_truth}[first.t_ns]
    assert first.t_ns - result.ground_truth[0].t_ns < 4.5e9
    assert np.linalg.norm(first.velocity_world_m_s) == pytest.approx(
        np.linalg.norm(truth.velocity_world_m_s), rel=0.25)
    early = [s for s in result.states if s.t_ns - first.t_ns <= 3e9]
    odom = runner.metrics_against(early, result.ground_truth, config, odom=True)
    assert odom['ate_rmse_m'] < 0.3, odom
    odom = runner.metrics_against(result.states, result.ground_truth, config, odom=True)
    assert odom['ate_rmse_m'] < 10.0, odom  # not the 22 m of a start at zero speed


def one_camera_from(tmp_path, offset_s, max_wait_s):
    """Run the day bag cut ``offset_s`` in, one camera, the alignment waiting at most so long."""
    from brightvo_core import runner
    from brightvo_core.config import load_config
    from brightvo_core.datasets.rosbag import write_from

    bag = write_from(ROOT / 'bags' / 'sim_day.mcap', tmp_path / 'cut.mcap', offset_s)
    config = runner.bag_extrinsics(bag, load_config(ROOT / 'config' / 'sim.yaml'))
    config = dataclasses.replace(config, backend=dataclasses.replace(
        config.backend, vi_align_max_wait_s=max_wait_s))
    return runner.run_pass(bag, config, runner.make_frontend('tracks', bag, config, mono=True))


def test_an_alignment_that_waits_too_long_gives_way_to_the_rough_start(tmp_path):
    # vi_align_max_wait_s shorter than the first window: the old start (speed unknown) at once
    result = one_camera_from(tmp_path, 15.0, 0.5)
    assert result.counters['alignments given up'] == 1
    assert result.counters.get('alignments', 0) == 0
    assert len(result.states) > 30  # of the 50 frames after the cut
    # it goes on trying, every 2 s from 0.5 s after the give-up: at 1, 3 and 5 s of the
    # 5 s left (tries every 0.5 s, as before the give-up, made 8; measured, session 24)
    assert 2 <= result.timings['alignment']['n'] <= 3


def test_the_alignment_goes_on_after_a_rough_start_and_replaces_it(tmp_path):
    """
    Replace a rough start by the alignment that goes on: its speed is right for 3 s.

    Given up after 0.5 s, the day bag cut 6 s in starts rough (at 0 m/s against 6.3), and the
    alignment, still trying (every 2 s from 0.5 s after the give-up), replaces it 5.1 s after
    the cut at 6.65 m/s against 6.33 (measured; 3 s after with tries every 0.5 s). Before,
    the rough start stayed: on the 60 s night drive of seed 3 cut 5 s in, the speed ran to
    83 m/s before a reset (35.6 m ATE after 13 s; 8.4 m with the alignment going on).
    """
    from brightvo_core.types import EstimatorStatus

    result = one_camera_from(tmp_path, 6.0, 0.5)
    assert result.counters['alignments given up'] == 1
    assert result.counters['rough starts replaced'] == 1
    assert result.counters['initialisations'] == 2
    states = result.states
    replaced = next(i for i in range(1, len(states))
                    if states[i].status == EstimatorStatus.INITIALISING
                    and states[i - 1].status != EstimatorStatus.INITIALISING)
    truth = {s.t_ns: s for s in result.ground_truth}
    t0 = states[replaced].t_ns
    for state in states[replaced:]:
        if state.t_ns - t0 > 3e9:
            break
        assert np.linalg.norm(state.velocity_world_m_s) == pytest.approx(
            np.linalg.norm(truth[state.t_ns].velocity_world_m_s), rel=0.15)


@pytest.mark.parametrize('wait_s, ok', [(0.0, True), (-1.0, False)])
def test_max_wait_zero_turns_the_alignment_off_and_negative_is_refused(wait_s, ok):
    from brightvo_core.errors import ConfigError

    backend = dataclasses.replace(BackendConfig(), vi_align_max_wait_s=wait_s)
    if ok:
        backend.validate()
    else:
        with pytest.raises(ConfigError, match='vi_align_max_wait_s'):
            backend.validate()


def test_a_pull_away_seen_before_the_imu_spoke_is_not_taken_for_a_stop(tmp_path):
    # 3 s into the day drive the car pulls away at 1.1 m/s. The first pair moves its tracks
    # 0.39 px while the IMU has one sample (the start waits); with the tracker's noise floor
    # the next pair moves 0.28 px, under the 0.3 px threshold: forgetting the first pair made
    # this a still start (zero speed, 12.7 m ATE), remembering it aligns (measured 5.3 m)
    from brightvo_core import runner
    from brightvo_core.config import load_config
    from brightvo_core.datasets.rosbag import write_from
    from brightvo_core.frontends.tracks import TrackFrontend
    from brightvo_core.tracking import TrackerConfig

    bag = write_from(ROOT / 'bags' / 'sim_day.mcap', tmp_path / 'pull_away.mcap', 3.0)
    config = runner.bag_extrinsics(bag, load_config(ROOT / 'config' / 'sim.yaml'))
    pairwise = runner.make_frontend('tracks', bag, config, mono=True).pairwise
    frontend = TrackFrontend(pairwise, TrackerConfig(noise_floor=0.0015))
    result = runner.run_pass(bag, config, frontend)
    assert result.counters.get('alignments') == 1, result.counters
    assert np.linalg.norm(result.states[0].velocity_world_m_s) > 3.0
