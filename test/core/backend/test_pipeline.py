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
The VioPipeline on simulated drives with a ground-truth-plus-noise front end.

Accuracy goals of the back-end issue: fused better than VO-only and IMU-only, gravity within
1 deg, accelerometer bias converging, consistent covariance (NEES), and every degraded mode
(no IMU, IMU gaps, VO gaps, bag loops, standing still) handled without crashing.
"""

import dataclasses
import itertools

from brightvo_core.config import BrightVOConfig
from brightvo_core.evaluation.consistency import nees
from brightvo_core.evaluation.report import evaluate
from brightvo_core.evaluation.trajectory import Trajectory
from brightvo_core.geometry import invert_transform
from brightvo_core.pipeline import VioPipeline
from brightvo_core.types import EstimatorStatus, ImuSample
import numpy as np
import pytest
from simulated_drive import make_drive, NoisyTruthFrontend, run_pipeline

S = 1_000_000_000


def with_backend(config, **changes):
    return dataclasses.replace(config, backend=dataclasses.replace(config.backend, **changes))


@pytest.fixture(scope='module')
def config():
    return BrightVOConfig()


@pytest.fixture(scope='module')
def drive(config):
    return make_drive(config, 60.0, seed=1)


def run(config, drive, mode='fused', **frontend_options):
    cfg = with_backend(config, mode=mode)
    frontend = NoisyTruthFrontend(drive.truth, cfg.extrinsics.T_body_cam, seed=5,
                                  **frontend_options)
    pipeline = VioPipeline(cfg, frontend)
    return pipeline, run_pipeline(pipeline, drive)


def trajectories(states, drive):
    stamps = sorted(states)
    est = Trajectory(np.stack([states[t].T_world_body for t in stamps]), stamps)
    ref = Trajectory(np.stack([drive.truth[t] for t in stamps]), stamps)
    return est, ref


def truth_in_odom(states, drive):
    """Ground truth expressed in the estimator's odom frame (anchored at the first state)."""
    t0 = min(states)
    T_truth_odom = drive.truth[t0] @ invert_transform(states[t0].T_world_body)
    return {t: invert_transform(T_truth_odom) @ drive.truth[t] for t in states}


@pytest.fixture(scope='module')
def fused(config, drive):
    return run(config, drive, 'fused')


def test_fused_beats_vo_only_and_imu_only(config, drive, fused):
    results = {'fused': evaluate(*trajectories(fused[1], drive))}
    for mode in ('vo', 'imu'):
        results[mode] = evaluate(*trajectories(run(config, drive, mode)[1], drive))
    ate = {mode: r['ate_rmse_m'] for mode, r in results.items()}
    assert ate['fused'] < 0.8 * ate['vo'], ate
    assert ate['fused'] < 0.1 * ate['imu'], ate
    assert results['fused']['kitti_t_rel_pct'] < results['vo']['kitti_t_rel_pct']


def test_every_frame_gets_an_estimate(drive, fused):
    pipeline, states = fused
    assert sorted(states) == list(drive.frame_t_ns)  # the first frame's, where it starts
    assert pipeline.counters['resets'] == 0
    statuses = [states[t].status for t in sorted(states)]
    assert statuses[0] is EstimatorStatus.INITIALISING
    assert statuses[-1] is EstimatorStatus.TRACKING


def test_gravity_within_1_deg_and_accelerometer_bias_converges(drive, fused):
    _, states = fused
    truth = truth_in_odom(states, drive)
    late = [t for t in sorted(states) if t > 30 * S]
    for t in late:
        up_est = states[t].T_world_body[:3, :3].T @ [0, 0, 1]
        up_true = truth[t][:3, :3].T @ [0, 0, 1]
        assert np.degrees(np.arccos(np.clip(up_est @ up_true, -1, 1))) < 1.0
    # the vertical bias is observable from gravity at once; the horizontal ones only through
    # turns (they trade against tilt), so they converge more slowly on a mostly planar drive
    true_bias = drive.imu_truth.accel_bias_m_s2[-1]
    start_error = np.linalg.norm(true_bias)  # the estimate starts at zero
    final = states[late[-1]].accel_bias_m_s2
    assert np.linalg.norm(final - true_bias) < 0.8 * start_error
    for t in late:
        i = int((t - drive.imu[0].t_ns) // (drive.imu[1].t_ns - drive.imu[0].t_ns))
        assert abs(states[t].accel_bias_m_s2[2] - drive.imu_truth.accel_bias_m_s2[i][2]) < 0.005
    gyro_error = states[late[-1]].gyro_bias_rad_s - drive.imu_truth.gyro_bias_rad_s[-1]
    assert np.degrees(np.abs(gyro_error)).max() < 0.05


def test_position_covariance_is_consistent(config, drive):
    # An honest front end (white noise that its covariance describes): NEES ~ 3 for 3-D.
    _, states = run(config, drive, 'fused', scale_walk_per_sqrt_s=0.0)
    truth = truth_in_odom(states, drive)
    nees = []
    for t, state in states.items():
        error = state.T_world_body[:3, 3] - truth[t][:3, 3]
        nees.append(error @ np.linalg.solve(state.pose_covariance_ros[:3, :3], error))
    assert 1.0 < np.mean(nees) < 9.0, np.mean(nees)


def test_odom_covariance_is_consistent_and_survives_a_reset(config, drive):
    # the odom pose drifts off the estimate (it never takes the window's corrections of the
    # past) and goes on through resets: its covariance must cover both
    cfg = with_backend(config, mode='fused')
    pipeline = VioPipeline(cfg, NoisyTruthFrontend(drive.truth, cfg.extrinsics.T_body_cam,
                                                   seed=5, scale_walk_per_sqrt_s=0.0))
    states, reset_at = {}, drive.frame_t_ns[350]
    for item in drive.events():
        if isinstance(item, ImuSample):
            pipeline.add_imu(item)
            continue
        if item.t_ns == reset_at:
            pipeline.reset('requested')
        for state in pipeline.add_image(item):
            states[state.t_ns] = state
    stamps = sorted(states)
    est = Trajectory(np.stack([states[t].T_odom_body for t in stamps]), stamps)
    ref = Trajectory(np.stack([drive.truth[t] for t in stamps]), stamps)
    result = nees(est, [states[t].odom_covariance_ros for t in stamps], ref, 1000).summary()
    assert 1.0 < result['nees_position_mean'] < 9.0, result
    # the heading's variance is chained, the bias-explained parts of its turns correlated
    # (measured 1.02; 4.3 as a random walk alone, 0.25 the estimate's plus the offset). One
    # dof: a consistent heading gives 1, and half of that is still within reason
    assert 0.5 < result['nees_yaw_mean'] < 9.0, result
    before = max(t for t in stamps if t < reset_at)
    after = min(t for t in stamps if t > reset_at)
    variance = {t: np.trace(states[t].odom_covariance_ros[:3, :3]) for t in (before, after)}
    assert variance[after] >= variance[before] > 0.01, variance
    # the estimate's own covariance starts again with its new world frame
    assert np.trace(states[after].pose_covariance_ros[:3, :3]) < 0.1 * variance[before]


def test_covariance_is_published_in_ros_order_and_grows_without_absolute_reference(fused):
    _, states = fused
    first, last = states[min(states)], states[max(states)]
    for state in (first, last):
        cov = state.pose_covariance_ros
        np.testing.assert_allclose(cov, cov.T, atol=1e-12)
        assert np.all(np.linalg.eigvalsh(cov) > 0)
    # position (first block in ROS order) grows with distance; roll/pitch stay bounded
    position_variance = [np.trace(s.pose_covariance_ros[:3, :3]) for s in (first, last)]
    assert position_variance[1] > 10 * position_variance[0]
    assert np.sqrt(last.pose_covariance_ros[3, 3]) < np.radians(1.0)


_VO_ONLY = {}


def run_vo_only_cache(drive):
    if id(drive) not in _VO_ONLY:
        _VO_ONLY[id(drive)] = run(BrightVOConfig(), drive, 'vo')[1]
    return _VO_ONLY[id(drive)]


def test_vo_only_without_any_imu(config, drive):
    cfg = with_backend(config, mode='vo')
    pipeline = VioPipeline(cfg, NoisyTruthFrontend(drive.truth, cfg.extrinsics.T_body_cam))
    states = {}
    for frame in drive.frames():  # no IMU sample at all
        for state in pipeline.add_image(frame):
            states[state.t_ns] = state
    assert sorted(states) == list(drive.frame_t_ns)  # one per frame, the first one's too
    assert {s.status for s in states.values() if s.t_ns > 3 * S} == {EstimatorStatus.VO_ONLY}
    assert evaluate(*trajectories(states, drive))['kitti_t_rel_pct'] < 5.0


def test_imu_gap_falls_back_to_vo_and_reattaches(config, drive):
    gap = (20 * S, 23 * S)
    gappy = dataclasses.replace(drive, imu=[s for s in drive.imu
                                            if not gap[0] < s.t_ns < gap[1]])
    pipeline, states = run(config, gappy)
    in_gap = [states[t].status for t in states if gap[0] + S // 5 < t < gap[1]]
    after = [states[t].status for t in states if t > gap[1] + S]
    assert set(in_gap) == {EstimatorStatus.VO_ONLY}
    assert set(after) == {EstimatorStatus.TRACKING}
    assert pipeline.counters['keyframes without IMU'] >= 29
    assert pipeline.counters['resets'] == 0


def test_short_vo_gap_is_bridged_by_imu_and_a_long_one_resets(config, drive):
    short = set(drive.frame_t_ns[200:205].tolist())  # 0.5 s
    pipeline, states = run(config, drive, drop=short)
    assert all(states[t].status is EstimatorStatus.IMU_ONLY for t in short)
    assert pipeline.counters['resets'] == 0
    long_gap = set(drive.frame_t_ns[200:240].tolist())  # 4 s > max_imu_only_s
    pipeline, states = run(config, drive, drop=long_gap)
    assert pipeline.counters['reset: no visual motion for over 2.0 s'] == 1
    assert max(states) == drive.frame_t_ns[-1]  # tracking resumed after the gap


def test_bag_loop_resets_and_starts_again(config, drive):
    short = drive.until(20.0)
    cfg = with_backend(config, mode='fused')
    pipeline = VioPipeline(cfg, NoisyTruthFrontend(drive.truth, cfg.extrinsics.T_body_cam))
    first = run_pipeline(pipeline, short)
    second = run_pipeline(pipeline, short)  # the bag plays again from its start
    assert pipeline.counters['reset: time went backwards'] == 1
    assert len(second) >= len(first) - 1


def test_vehicle_waiting_does_not_drift(drive, fused):
    _, states = fused
    speed = np.linalg.norm(drive.motion.sample(drive.frame_t_ns / 1e9).velocity_world_m_s,
                           axis=1)
    still = [t for t, v in zip(drive.frame_t_ns, speed, strict=True) if v == 0.0 and t in states]
    assert len(still) > 40
    # consecutive still frames: the published (odom) pose moves by less than 1 cm per second
    # of waiting, and never jumps
    runs = np.split(np.array(still), np.flatnonzero(np.diff(still) > S // 10 + 1) + 1)
    checked = 0
    for group in runs:
        if len(group) >= 10:
            odom = np.array([states[t].T_odom_body[:3, 3] for t in group])
            assert np.linalg.norm(odom[-1] - odom[0]) < 0.01 * (group[-1] - group[0]) / S
            assert np.linalg.norm(np.diff(odom, axis=0), axis=1).max() < 0.005
            checked += 1
    assert checked >= 2


def test_odom_pose_is_continuous_and_close_to_the_estimate(drive, fused):
    _, states = fused
    stamps = sorted(states)
    _, ref = trajectories(states, drive)
    odom = Trajectory(np.stack([states[t].T_odom_body for t in stamps]), stamps)
    steps_true = [invert_transform(drive.truth[a]) @ drive.truth[b]
                  for a, b in itertools.pairwise(stamps)]
    steps_odom = [invert_transform(a) @ b for a, b in itertools.pairwise(odom.poses)]
    jump = max(np.linalg.norm(s[:3, 3] - t[:3, 3])
               for s, t in zip(steps_odom, steps_true, strict=True))
    assert jump < 0.1  # at up to 12 m/s: no step is off by more than 10 cm
    assert evaluate(odom, ref)['kitti_t_rel_pct'] < evaluate(
        *trajectories(run_vo_only_cache(drive), drive))['kitti_t_rel_pct']


def test_odom_tilt_is_the_estimates_own(drive, fused):
    # only position and heading are chained; roll and pitch, which gravity makes observable,
    # are the solution's, so tilt errors do not add up into the odom pose (and its height)
    _, states = fused
    for state in states.values():
        up_odom = state.T_odom_body[:3, :3].T @ [0.0, 0.0, 1.0]
        up_world = state.T_world_body[:3, :3].T @ [0.0, 0.0, 1.0]
        assert np.allclose(up_odom, up_world, atol=1e-9)
    truth = truth_in_odom(states, drive)
    height_error = max(abs(s.T_odom_body[2, 3] - truth[t][2, 3]) for t, s in states.items())
    assert height_error < 1.0


def test_failed_updates_recover_instead_of_stopping(config, drive):
    # GTSAM's Cholesky path throws IndeterminantLinearSystem on this VO + IMU graph (QR does
    # not): every failure must be absorbed by a re-seed, and tracking goes on.
    short = drive.until(25.0)
    cfg = with_backend(config, factorization='CHOLESKY')
    pipeline = VioPipeline(cfg, NoisyTruthFrontend(drive.truth, cfg.extrinsics.T_body_cam))
    states = run_pipeline(pipeline, short)
    assert pipeline.smoother.recoveries + pipeline.counters['resets'] > 0
    assert EstimatorStatus.DEGRADED in {s.status for s in states.values()}
    assert max(states) == short.frame_t_ns[-1]


def test_bad_imu_samples_are_counted_not_fatal(config, drive):
    cfg = with_backend(config, mode='fused')
    pipeline = VioPipeline(cfg, NoisyTruthFrontend(drive.truth, cfg.extrinsics.T_body_cam))
    events = drive.events()[:3000]
    for item in events:
        if isinstance(item, ImuSample):
            pipeline.add_imu(item)
            pipeline.add_imu(item)  # duplicate
            pipeline.add_imu(ImuSample(item.t_ns + 1, [0, 0, 1e3], [0, 0, 9.8]))  # absurd
        else:
            pipeline.add_image(item)
    assert pipeline.imu.counts['duplicate timestamp'] > 1000
    assert pipeline.imu.counts['out of sensor range'] > 1000
    assert pipeline.smoother.initialised


def test_imu_rate_propagation_follows_the_truth(config, drive, fused):
    cfg = with_backend(config, mode='fused')
    pipeline = VioPipeline(cfg, NoisyTruthFrontend(drive.truth, cfg.extrinsics.T_body_cam))
    errors = []
    keyframe_truth = None
    for item in drive.events()[:8000]:
        if isinstance(item, ImuSample):
            pipeline.add_imu(item)
            state = pipeline.propagate()
            if state is not None and keyframe_truth is not None:
                T_true = drive.motion.sample([state.t_ns / 1e9]).T_world_body[0]
                step_true = invert_transform(keyframe_truth[1]) @ T_true
                step_est = invert_transform(keyframe_truth[0]) @ state.T_world_body
                errors.append(np.linalg.norm(step_true[:3, 3] - step_est[:3, 3]))
        else:
            for state in pipeline.add_image(item):
                keyframe_truth = (state.T_world_body, drive.truth[state.t_ns])
    assert len(errors) > 5000
    assert np.median(errors) < 0.02  # within 0.1 s of the last keyframe


def test_a_pipeline_that_needs_a_front_end_says_so(config):
    from brightvo_core.errors import EstimatorError

    with pytest.raises(EstimatorError, match='needs a front end'):
        VioPipeline(config, None)


def gnss_fixes(drive, rate_hz=5.0, sigma_m=0.5, seed=8):
    """NavSatFix-like fixes of the true antenna position (world x = east, y = north)."""
    from brightvo_core.geodesy import wgs84_from_enu
    from brightvo_core.types import GnssFix

    rng = np.random.default_rng(seed)
    origin = (48.1375, 11.5755, 520.0)
    stamps = np.arange(1 * S + 10_000_000, drive.frame_t_ns[-1], int(S / rate_hz))
    positions = drive.motion.sample(stamps / 1e9).T_world_body[:, :3, 3]
    cov = np.diag([sigma_m ** 2, sigma_m ** 2, (2 * sigma_m) ** 2])
    return [GnssFix(int(t), *wgs84_from_enu(p + rng.normal(0, 1, 3) * np.sqrt(np.diag(cov)),
                                            origin), cov)
            for t, p in zip(stamps, positions, strict=True)]


def test_gnss_bounds_the_drift(config):
    drive = make_drive(config, 120.0, seed=4)
    fixes = gnss_fixes(drive)
    results = {}
    for use_gnss in (False, True):
        cfg = with_backend(config, mode='fused')
        frontend = NoisyTruthFrontend(drive.truth, cfg.extrinsics.T_body_cam, seed=5)
        pipeline = VioPipeline(cfg, frontend)
        items = drive.events() + (fixes if use_gnss else [])
        items.sort(key=lambda x: x.t_ns)
        states = {}
        for item in items:
            if isinstance(item, ImuSample):
                pipeline.add_imu(item)
            elif hasattr(item, 'latitude_deg'):
                pipeline.add_gnss(item)
            else:
                for state in pipeline.add_image(item):
                    states[state.t_ns] = state
        results[use_gnss] = (pipeline, evaluate(*trajectories(states, drive)))
    without, with_gnss = results[False][1], results[True][1]
    pipeline = results[True][0]
    assert pipeline.gnss.counters['gnss alignments'] == 1
    assert pipeline.gnss.counters['gnss factors'] > 300
    assert with_gnss['ate_rmse_m'] < 0.5 * without['ate_rmse_m'], (with_gnss, without)
    assert with_gnss['ate_rmse_m'] < 1.0


class DirectionOnlyFrontend(NoisyTruthFrontend):
    """One camera's two-view motion: the true turn and direction, some directions far off."""

    metric = False

    def __init__(self, *args, spoiled=(), **kwargs):
        super().__init__(*args, **kwargs)
        self.spoiled = set(spoiled)

    def estimate(self, previous, current):
        relative = super().estimate(previous, current)
        T = invert_transform(self.T_body_cam) @ invert_transform(
            self.poses[previous.t_ns]) @ self.poses[current.t_ns] @ self.T_body_cam
        direction = T[:3, 3] / max(np.linalg.norm(T[:3, 3]), 1e-9)
        if current.t_ns in self.spoiled:  # 40 deg off, about the camera's vertical
            c, s = np.cos(0.7), np.sin(0.7)
            direction = np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]]) @ direction
        T[:3, 3] = direction
        cov = np.diag([1e-6] * 3 + [np.radians(1.0) ** 2] * 3)
        return dataclasses.replace(relative, T_cprev_ccur=T, covariance_rot_trans=cov,
                                   metric=False)


def test_a_two_view_direction_far_from_the_imus_is_left_out(config, drive):
    """
    One camera's direction-only motion, 40 deg off at a sigma of 1, now and then.

    Held across its direction such a motion pulls the step's length to nothing (a turn of
    the day drive, seed 2: the speed fell from 8 to 1.3 m/s in half a second); the smoother
    leaves out a direction more than 3 sigmas (its own and the prediction's) from the IMU's.
    """
    from unittest import mock

    import brightvo_core.backend.smoother as smoother_module

    short = drive.until(30.0)
    spoiled = set(short.frame_t_ns[60::25].tolist())  # moving by then; every 2.5 s

    def ate(gate_sigmas):
        frontend = DirectionOnlyFrontend(short.truth, config.extrinsics.T_body_cam, seed=5,
                                         spoiled=spoiled)
        pipeline = VioPipeline(config, frontend)
        with mock.patch.object(smoother_module, '_DIRECTION_GATE_SIGMAS', gate_sigmas):
            states = run_pipeline(pipeline, short)
        est, ref = trajectories(states, short)
        return evaluate(est, ref)['ate_rmse_m'], pipeline.counters

    gated, counters = ate(3.0)
    assert counters['two-view directions rejected'] >= len(spoiled), counters
    # a few true ones too, as the car starts (measured: 18 of 290 frames for 10 spoiled)
    assert counters['two-view directions rejected'] <= 2 * len(spoiled), counters
    held, _ = ate(np.inf)
    assert gated < 0.1 * held, (gated, held)  # measured: 0.26 against 19.5 m


class BlindToMotionFrontend(NoisyTruthFrontend):
    """A front end that sees no motion at all on some frames (a network in the dark)."""

    def __init__(self, *args, blind=(), **kwargs):
        super().__init__(*args, **kwargs)
        self.blind = set(blind)

    def estimate(self, previous, current):
        relative = super().estimate(previous, current)
        if current.t_ns not in self.blind:
            return relative
        T = relative.T_cprev_ccur.copy()
        T[:3, 3] = 0.0
        return dataclasses.replace(relative, T_cprev_ccur=T)


def test_a_car_accelerating_is_not_taken_for_standing_still(config, drive):
    """
    A zero translation from the camera while the IMU feels the car accelerate is no rest.

    A steady acceleration has as little spread as rest, so the IMU's spread test passes it.
    The network at midnight saw no motion in a car pulling away at 2 m/s (2.8 m/s^2); held
    still there, the window jumped 46 m and tilted by 3.6 deg (60 s drive 403).
    """
    short = drive.until(40.0)
    t_s = short.frame_t_ns / 1e9
    motion = short.motion.sample(t_s)
    accel = np.linalg.norm(np.gradient(motion.velocity_world_m_s, t_s, axis=0), axis=1)
    speed = np.linalg.norm(motion.velocity_world_m_s, axis=1)
    candidates = short.frame_t_ns[(accel > 1.0) & (speed > 0.5)]
    blind = set(candidates[::20].tolist())
    assert len(blind) >= 5, len(blind)

    def run_with(max_accel, blind):
        cfg = with_backend(config, still_max_accel_m_s2=max_accel)
        frontend = BlindToMotionFrontend(short.truth, cfg.extrinsics.T_body_cam, seed=5,
                                         blind=blind)
        pipeline = VioPipeline(cfg, frontend)
        states = run_pipeline(pipeline, short)
        est, ref = trajectories(states, short)
        return evaluate(est, ref)['ate_rmse_m'], pipeline.counters

    clean, clean_counters = run_with(config.backend.still_max_accel_m_s2, ())
    gated, gated_counters = run_with(config.backend.still_max_accel_m_s2, blind)
    held, held_counters = run_with(1e6, blind)
    # the true stops are still found; the blind frames are turned away
    assert gated_counters['still keyframes'] == clean_counters['still keyframes'], (
        gated_counters, clean_counters)
    assert held_counters['still keyframes'] > gated_counters['still keyframes']
    assert gated < 1.5 * clean and gated < 0.5 * held, (clean, gated, held)
