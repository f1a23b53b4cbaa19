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
Landmarks of feature tracks in the smoother (the ``tracks`` front end).

The claim is accuracy: on the same bags the landmarks must beat the pairwise front end they
replace, by the margins measured when they were written (README's table). Then the
bookkeeping that keeps the window consistent: gating, and what leaves with old keyframes.
"""

import dataclasses
import functools
from pathlib import Path
from unittest import mock

from brightvo_core import runner
from brightvo_core.backend.landmarks import LandmarkConfig, LandmarkWindow
from brightvo_core.backend.smoother import SlidingWindowSmoother
from brightvo_core.config import BackendConfig, BrightVOConfig, load_config
from brightvo_core.tracking import TrackedFrame
from brightvo_core.types import StateEstimate
from conftest import shared_path
import gtsam
from gtsam.symbol_shorthand import L, X
import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[3]
K = np.array([[400.0, 0.0, 320.0], [0.0, 400.0, 240.0], [0.0, 0.0, 1.0]])
SLOTS = {}  # (bag, front end, mono) -> [(factor slots, live factors)] per keyframe


@functools.cache
def odometry_ate(bag, frontend, mono=False):
    """
    Run a sample bag: (odometry ATE, states, counters, front end, keyframe stamps).

    Each keyframe's stamp comes with the smoother's factor slots after it (``SLOTS``).
    """
    path = ROOT / 'bags' / bag
    config = runner.bag_extrinsics(path, load_config(ROOT / 'config' / 'sim.yaml'))
    made = runner.make_frontend(frontend, path, config, mono=mono)
    keyframe_ns = []
    slots = SLOTS.setdefault((bag, frontend, mono), [])
    add = SlidingWindowSmoother.add_keyframe

    def recorded(self, t_ns, *args, **kwargs):
        keyframe_ns.append(t_ns)
        recovered = add(self, t_ns, *args, **kwargs)
        factors = self._smoother.getFactors()
        slots.append((factors.size(), sum(factors.exists(i) for i in range(factors.size()))))
        return recovered

    with mock.patch.object(SlidingWindowSmoother, 'add_keyframe', recorded):
        result = runner.run_pass(path, config, made)
    metrics = runner.metrics_against(result.states, result.ground_truth, config, odom=True)
    return metrics['ate_rmse_m'], len(result.states), result.counters, made, keyframe_ns


@pytest.mark.parametrize('bag, mono, ratio', [
    # measured: 0.218 vs 0.547 m (day, stereo; 0.182 while stereo points dropped their old
    # observations, which the 60 s drives paid for: 0.36 against 0.21 m), 0.462 vs 1.056 m
    # (night, stereo), 0.223 vs 15.6 m (day, left camera only): with the IMU each time.
    # Session 22 (KLT window 15 px; one camera's two-view directions gated by the IMU's
    # prediction, which took its pairwise front end from 24.4 to 5.6 m): 0.080, 0.210 and
    # 0.554 m for the tracks. Session 34: standing still needs a mean acceleration near zero,
    # and the pairwise one-camera front end, taken for still in four frames of hard
    # acceleration before, went from 5.59 to 0.74 m; the tracks' 0.253 m did not change
    ('sim_day.mcap', False, 0.5), ('sim_night.mcap', False, 0.65), ('sim_day.mcap', True, 0.5)])
def test_landmarks_beat_the_pairwise_front_end(bag, mono, ratio):
    tracks, n, counters, frontend, _ = odometry_ate(bag, 'tracks', mono)
    pairwise, n_pairwise, _, _, _ = odometry_ate(bag, 'geometric', mono)
    assert n >= n_pairwise - 1 and counters.get('resets', 0) == 0, counters
    assert tracks < ratio * pairwise, (tracks, pairwise)
    assert frontend.stereo == (not mono)


def test_the_window_stays_bounded():
    """Points leave with the keyframes that saw them: their count does not grow with time."""
    _, _, _, frontend, _ = odometry_ate('sim_day.mcap', 'tracks')
    # one second of keyframes (10 at most at 10 Hz), up to 60 points seen in each: a few
    # hundred at most
    assert 0 < len(frontend.window) < 1500
    # nor do the smoother's factor slots: new factors take removed ones' (each kept a slot
    # before, 11,176 on this 20 s bag against 602 live, and the update's cost grew with them)
    slots, live = np.array(SLOTS['sim_day.mcap', 'tracks', False]).T
    assert len(slots) > 50 and slots.max() < 2 * live.max(), (slots.max(), live.max())


def published(frontend, mono, scale):
    """Run the day sample bag with ``mono_position_variance_scale``: its states by stamp."""
    path = ROOT / 'bags' / 'sim_day.mcap'
    config = runner.bag_extrinsics(path, load_config(ROOT / 'config' / 'sim.yaml'))
    config = dataclasses.replace(config, backend=dataclasses.replace(
        config.backend, mono_position_variance_scale=scale))
    result = runner.run_pass(path, config, runner.make_frontend(frontend, path, config,
                                                                mono=mono))
    return {s.t_ns: s for s in result.states}


@pytest.mark.parametrize('frontend, mono, inflated', [
    ('tracks', True, True), ('tracks', False, False),
    ('hybrid', True, False)])  # the network measures one camera's scale: not inflated
def test_one_cameras_published_position_covariance_is_scaled_and_nothing_else(
        frontend, mono, inflated):
    # output only: the same estimates, and where one camera's tracks alone give the scale
    # the position block (and its correlations, by the root) times the scale
    plain, scaled = published(frontend, mono, 1.0), published(frontend, mono, 4.0)
    assert plain.keys() == scaled.keys() and len(plain) > 100
    factor = np.array([2.0, 2.0, 2.0, 1.0, 1.0, 1.0]) if inflated else np.ones(6)
    for t, state in plain.items():
        np.testing.assert_array_equal(scaled[t].T_world_body, state.T_world_body)
        np.testing.assert_array_equal(scaled[t].T_odom_body, state.T_odom_body)
        np.testing.assert_allclose(scaled[t].pose_covariance_ros,
                                   state.pose_covariance_ros * np.outer(factor, factor),
                                   rtol=1e-9, atol=1e-15)
    # the odom covariance adds the odom pose's offset to the estimate's: it grows, by less
    odom = [np.trace(scaled[t].odom_covariance_ros[:3, :3])
            / np.trace(state.odom_covariance_ros[:3, :3]) for t, state in plain.items()]
    if inflated:
        assert 1.0 < np.median(odom) <= 4.0 + 1e-9, np.median(odom)
    else:
        np.testing.assert_allclose(odom, 1.0)


def frame(index, ids, points, right_x=None, age=5):
    # age: frames the tracks were followed before (old enough to start points, by default)
    points = np.asarray(points, float)
    right = np.full(len(ids), np.nan) if right_x is None else np.asarray(right_x, float)
    return TrackedFrame(index * 100_000_000, np.asarray(ids, np.int64), points, points, right,
                        np.full(len(ids), age, np.int64))


def test_a_point_starts_only_from_a_track_followed_for_two_frames():
    """A stereo match of a corner just detected may be noise: its depth would be random."""
    window = LandmarkWindow(K, np.eye(4), baseline_m=0.5)
    for age in (0, 1):
        factors, _, keys = window.observe(age, frame(age, [7], [[320.0, 240.0]], [300.0],
                                                     age=age), np.eye(4))
        assert factors == [] and keys == []
    _, values, keys = window.observe(2, frame(2, [7], [[320.0, 240.0]], [300.0], age=2),
                                     np.eye(4))
    np.testing.assert_allclose(values.atPoint3(keys[0][0]), [0.0, 0.0, 10.0])


def test_a_stereo_point_starts_at_its_depth_and_a_far_miss_ends_its_track():
    window = LandmarkWindow(K, np.eye(4), baseline_m=0.5)
    # depth = f B / d = 400 * 0.5 / 20 = 10 m, straight ahead
    factors, values, keys = window.observe(0, frame(0, [7], [[320.0, 240.0]], [300.0]),
                                           np.eye(4))
    assert len(keys) == 1 and len(factors) == 2  # the weak prior and the stereo factor
    np.testing.assert_allclose(values.atPoint3(keys[0][0]), [0.0, 0.0, 10.0])
    # the camera moved 1 m forward: the point is still straight ahead, a match 30 px off is
    # not the same point
    forward = np.eye(4)
    forward[2, 3] = 1.0
    factors, _, keys = window.observe(1, frame(1, [7], [[350.0, 240.0]]), forward)
    assert factors == [] and window.counts['gated'] == 1
    factors, _, _ = window.observe(2, frame(2, [7], [[320.0, 240.0]]), forward)
    assert factors == []  # the track stays ended


def test_a_frame_darker_than_the_limit_observes_no_landmarks_and_starts_none():
    """Headlights only (the hybrid front end's limit, 1): the network carries such frames."""
    window = LandmarkWindow(K, np.eye(4), baseline_m=0.5, config=LandmarkConfig(max_darkness=1.0))
    _, _, keys = window.observe(0, frame(0, [7], [[320.0, 240.0]], [300.0]), np.eye(4))
    assert len(keys) == 1
    dark = dataclasses.replace(frame(1, [7, 8], [[320.0, 240.0], [100.0, 200.0]],
                                     [300.0, 80.0]), darkness=1.5)
    factors, values, keys = window.observe(1, dark, np.eye(4))
    assert factors == [] and values.size() == 0 and keys == [] and len(window) == 1
    # lit again: the point from before the dark is observed, and the new track starts one
    factors, values, keys = window.observe(2, frame(2, [7, 8], [[320.0, 240.0], [100.0, 200.0]],
                                                    [300.0, 80.0]), np.eye(4))
    assert len(keys) == 2 and len(window) == 2
    # without the limit (the tracks front end alone) the dark frame observes as before
    plain = LandmarkWindow(K, np.eye(4), baseline_m=0.5)
    plain.observe(0, frame(0, [7], [[320.0, 240.0]], [300.0]), np.eye(4))
    factors, _, _ = plain.observe(1, dark, np.eye(4))
    assert len(factors) >= 1


@pytest.mark.parametrize('darkness, settle_keyframes, redescends',
                         [(1.0, 0, True), (2.0, 0, False), (1.0, 15, False)])
def test_a_lit_stereo_frame_gives_a_far_match_no_pull(darkness, settle_keyframes, redescends):
    """
    Tukey in a lit stereo frame of a settled window: a match beyond 4 sigmas adds no error.

    Huber's error goes on growing in a dark frame and in a window that has just started.
    """
    def error_of_a_match(off_sigmas):
        config = LandmarkConfig(tukey_after_keyframes=settle_keyframes)
        window = LandmarkWindow(K, np.eye(4), baseline_m=0.5, config=config)
        _, values, _ = window.observe(0, frame(0, [7], [[320.0, 240.0]], [300.0]), np.eye(4))
        values.insert(X(1), gtsam.Pose3())  # the camera did not move: the point is where it was
        u = 320.0 + off_sigmas * window.config.pixel_sigma_px * darkness
        seen = dataclasses.replace(frame(1, [7], [[u, 240.0]], [u - 20.0]), darkness=darkness)
        (factor,), _, _ = window.observe(1, seen, np.eye(4))
        return factor.error(values)

    near, far = error_of_a_match(6.0), error_of_a_match(7.0)  # both inside the 8-sigma gate
    assert near > 1.0
    if redescends:
        assert far == pytest.approx(near)
    else:
        assert far > 1.1 * near


@pytest.mark.parametrize('noise_px', [0.6, 0.15])
def test_the_pixel_sigma_is_calibrated_to_the_cameras_noise(noise_px):
    """
    From the nominal 0.25 px the window's sigma moves to the observations' noise.

    Each keyframe's residuals against the solution (here the truth) enter after its update.
    """
    rng = np.random.default_rng(3)
    truth = np.column_stack([rng.uniform(-4, 4, 60), rng.uniform(-2, 2, 60),
                             rng.uniform(8, 20, 60)])
    windows = [LandmarkWindow(K, np.eye(4), baseline_m=0.5, config=config)
               for config in (LandmarkConfig(), LandmarkConfig(calibration_residuals=0))]
    for window in windows:
        keys = None
        for k in range(12):
            T = np.eye(4)
            T[2, 3] = 0.1 * k  # forward
            p_cam = truth - T[:3, 3]
            uv = p_cam @ K.T
            left = uv[:, :2] / uv[:, 2:] + rng.normal(0, noise_px, (60, 2))
            right = left[:, 0] - 400 * 0.5 / p_cam[:, 2] + rng.normal(0, noise_px, 60)
            factors, _, stamps = window.observe(k, frame(k, range(60), left, right), T)
            window.placed(list(range(len(factors))))
            keys = keys or [key for key, _ in stamps]  # the first frame starts every point
            estimate = gtsam.Values()
            estimate.insert(X(k), gtsam.Pose3(T))
            for key, point in zip(keys, truth, strict=True):
                estimate.insert(key, point)
            window.refresh(estimate)
    calibrated, fixed = windows
    assert 0.95 * noise_px < calibrated.pixel_sigma_px < 1.2 * noise_px
    assert fixed.pixel_sigma_px == 0.25


def test_one_camera_waits_for_parallax_then_uses_every_observation():
    window = LandmarkWindow(K, np.eye(4))
    point = np.array([2.0, 0.0, 10.0])

    def seen_from(x):
        uv = K @ (point - [x, 0.0, 0.0])
        return [uv[:2] / uv[2]]

    poses = []
    for i, x in enumerate([0.0, 0.05, 0.5]):  # 0.3 deg, then 2.9 deg of parallax
        T = np.eye(4)
        T[0, 3] = x
        poses.append(window.observe(i, frame(i, [3], seen_from(x)), T))
    assert poses[0][0] == [] and poses[1][0] == []
    factors, values, keys = poses[2]
    assert len(factors) == 4  # prior + the three observations, the early ones included
    np.testing.assert_allclose(values.atPoint3(keys[0][0]), point, atol=1e-6)


def test_a_stereo_rigs_track_whose_rays_meet_behind_the_cameras_ends():
    """
    A track without a usable disparity waits for parallax; rays that diverge end it.

    Retried on every keyframe, such tracks were half the smoother stage on a sparse stretch.
    One camera's track waits on instead: its early poses may be what is wrong.
    """
    moved = np.eye(4)
    moved[0, 3] = 1.0
    for baseline_m, ends in ((0.5, True), (0.0, False)):
        window = LandmarkWindow(K, np.eye(4), baseline_m=baseline_m)
        window.observe(0, frame(0, [5], [[320.0, 240.0]]), np.eye(4))  # straight ahead
        # from 1 m to the right it is seen further right still: the rays (6 deg apart) diverge
        factors, _, _ = window.observe(1, frame(1, [5], [[360.0, 240.0]]), moved)
        assert factors == []
        # then it is seen where a point 10 m ahead would be: one camera triangulates it
        _, _, stamps = window.observe(2, frame(2, [5], [[280.0, 240.0]]), moved)
        assert len(stamps) == (0 if ends else 1)


def test_a_stereo_point_retires_folded_in_and_leaves_with_its_first_keyframe():
    window = LandmarkWindow(K, np.eye(4), baseline_m=0.5)
    factors, _, stamps = window.observe(0, frame(0, [1, 2], [[320.0, 240.0], [100.0, 200.0]],
                                                 [300.0, 80.0]), np.eye(4))
    window.placed(list(range(len(factors))))  # slots 0..3: prior, factor, prior, factor
    keys = [key for key, _ in stamps]
    factors, _, again = window.observe(1, frame(1, [1], [[320.0, 240.0]], [300.0]), np.eye(4))
    window.placed([10])
    # the same point, one more observation; it keeps its first keyframe's stamp, so that the
    # smoother marginalises it with that keyframe
    assert again == [(keys[0], 0)] and len(factors) == 1
    # keyframe 0 leaves the landmark window: both points retire. Their observations are
    # removed and come back, less certain: point 1's two at 4 x 0.25 px x sqrt(2), point
    # 2's one at 4 x 0.25 px
    slots, folded = window.leaving(1, marginalised=set())
    assert sorted(slots) == [1, 3, 10] and 1 not in window and 2 not in window
    sigmas = sorted((f.keys()[1], round(f.noiseModel().noise().sigmas()[0], 6)) for f in folded)
    assert sigmas == sorted([(keys[0], round(2 ** 0.5, 6))] * 2 + [(keys[1], 1.0)])
    # track 1 goes on: a new point with a new key, from this observation on
    factors, values, new = window.observe(2, frame(2, [1], [[320.0, 240.0]], [300.0]),
                                          np.eye(4))
    assert len(new) == 1 and new[0][0] not in keys and len(factors) == 2 and 1 in window
    np.testing.assert_allclose(values.atPoint3(new[0][0]), [0.0, 0.0, 10.0])
    window.placed([11, 12])
    # the smoother drops keyframe 0: the retired points go with it, their priors removed
    # first (marginalised, thousands of them would add up to a position fix)
    assert sorted(window.leaving(2, marginalised={0})[0]) == [0, 2]
    slots, _ = window.leaving(3, marginalised={1})
    assert slots == [12]  # the new point retires: its observation, not its prior


def seen_while_passing(point, config=None):
    """One camera passing ``point`` at x = 0, 0.5, 1 m: (window, the last stamps); slots 0, 1..."""
    window = LandmarkWindow(K, np.eye(4), config=config)
    slot = iter(range(100))
    for i, x in enumerate([0.0, 0.5, 1.0]):
        T = np.eye(4)
        T[0, 3] = x
        uv = K @ (point - [x, 0.0, 0.0])
        factors, _, stamps = window.observe(i, frame(i, [3], [uv[:2] / uv[2]]), T)
        window.placed([next(slot) for _ in factors])
    return window, stamps


def test_a_monocular_point_under_a_narrow_angle_drops_its_old_observations_and_lives_on():
    """Marginalised, a depth from a few degrees of parallax would lock into the prior."""
    # its rays from x = 0 and 1 m: 4.0 deg apart
    window, stamps = seen_while_passing(np.array([2.0, 0.0, 14.0]))
    assert stamps == [(stamps[0][0], 2)]  # stamped with its newest observation
    # triangulated at keyframe 1 (prior 0, observations 1 and 2), observed again at 2 (3)
    assert window.leaving(1, {0}) == ([1], [])  # keyframe 0's observation only
    assert window.leaving(2, {1}) == ([2], [])
    assert window.leaving(3, {2}) == ([3], []) and 3 not in window  # it leaves by its stamp


def test_a_monocular_point_under_a_wide_angle_folds_its_old_observations_in_and_lives_on():
    """
    Seen under mono_fold_parallax_rad or more, its leaving observations enter the prior.

    Dropped, they left the prior the IMU alone, and one camera's scale rested on the last
    second of tracks (module docstring).
    """
    point = np.array([3.0, 0.0, 6.0])  # its rays from x = 0 and 1 m: 8.1 deg apart
    window, stamps = seen_while_passing(point)
    # keyframe 0's observation is removed and comes back at 4 x 0.25 px (one observation):
    # on the same point, which goes on with keyframes 1 and 2
    slots, folded = window.leaving(1, {0})
    assert slots == [1] and 3 in window
    assert [(f.keys()[1], round(f.noiseModel().noise().sigmas()[0], 6)) for f in folded] == [
        (stamps[0][0], 1.0)]
    # the same point under a threshold narrower than its angle, and under a wider one
    for threshold, folds in ((0.13, True), (0.15, False)):
        window, _ = seen_while_passing(point, dataclasses.replace(
            LandmarkConfig(), mono_fold_parallax_rad=threshold))
        assert (len(window.leaving(1, {0})[1]) == 1) == folds, threshold


@pytest.mark.parametrize('frontend', ['tracks', 'hybrid'])
def test_without_imu_the_window_stays_chained(tmp_path, frontend):
    """KITTI odometry has no IMU: the pairwise pose chains keyframes whose points have left."""
    from brightvo_core.cli import main
    from brightvo_core.types import EstimatorStatus

    root = shared_path('kitti_odometry_head', 'dataset')
    bag = tmp_path / 'kitti.mcap'
    assert main(['convert', 'kitti', '--odometry', str(root), '--sequence', '01', '--out',
                 str(bag)]) == 0
    config = runner.bag_extrinsics(bag, load_config(ROOT / 'config' / 'kitti.yaml'))
    result = runner.run_pass(bag, config, runner.make_frontend(frontend, bag, config))
    assert len(result.states) == 51  # one pose per image
    # no update failed: with points marginalised before their keyframes, GTSAM's fixed-lag
    # smoother raised from its variable index here (hybrid, keyframe 12)
    assert EstimatorStatus.DEGRADED not in {s.status for s in result.states}
    smoother = runner.metrics_against(result.states, result.ground_truth, config)
    # measured 1.88 m over 51.8 m (pairwise: 1.79 m); with the chain cut it floated to 6.0 m
    assert smoother['ate_rmse_m'] < 3.0, smoother


@pytest.mark.parametrize('mode', ['fused', 'vo'])
def test_a_hovering_camera_makes_keyframes_only_at_the_longest_interval(euroc_bag, mode):
    # the real EuRoC snippet: the MAV barely moves (1.7 cm in 4.7 s), so its tracks show no
    # parallax; a keyframe every keyframe_max_interval_s (0.5 s) and the frames between come
    # from the last keyframe: by the IMU's prediction, or, without it, by the pairwise motion
    config = load_config(ROOT / 'config' / 'euroc.yaml')
    config = runner.bag_extrinsics(euroc_bag, dataclasses.replace(
        config, backend=dataclasses.replace(config.backend, mode=mode)))
    frontend = runner.make_frontend('tracks', euroc_bag, config)
    result = runner.run_pass(euroc_bag, config, frontend)
    stamps = [s.t_ns for s in result.states]
    assert len(stamps) >= 93 and np.all(np.diff(stamps) > 0), len(stamps)
    keyframes = len(stamps) - result.counters['frames between keyframes']
    assert 8 <= keyframes <= 14, result.counters
    odom = runner.metrics_against(result.states, result.ground_truth, config, odom=True)
    assert odom['ate_rmse_m'] < 0.005, odom  # measured 1.8 mm with IMU


@pytest.mark.parametrize('mono', [False, True])
def test_keyframes_follow_the_parallax(mono):
    # the day drive at 10 Hz: frames with little motion (the start, slow stretches) are
    # between keyframes, but never all of them, and at least one in 5 is a keyframe; no two
    # closer than backend.keyframe_min_interval_s while the landmarks carry the window (before
    # the interval, in the turns, 31 of 100 keyframes came 0.1 s after the last, stereo and
    # mono alike): by day that is all but a few, each counted
    _, n, counters, _, keyframe_ns = odometry_ate('sim_day.mcap', 'tracks', mono)
    between = counters['frames between keyframes']
    assert 0.2 * n < between < 0.8 * n, counters
    inside = np.diff(keyframe_ns) * 1e-9 < BackendConfig().keyframe_min_interval_s - 1e-3
    assert inside.sum() == counters.get('keyframes inside the interval (few landmarks)', 0)
    assert inside.sum() <= 0.05 * len(keyframe_ns), counters


def test_where_landmarks_do_not_carry_the_keyframe_interval_gives_way():
    # a keyframe with few landmark observations (a dark stretch) has the pairwise or network
    # pose as its visual measurement: then every frame past the parallax test goes in. Told
    # that the landmarks never carry, the day drive's turns make keyframes 0.1 s apart again
    carry = mock.PropertyMock(return_value=False)
    with mock.patch.object(SlidingWindowSmoother, 'landmarks_carry', carry):
        # not the cached run: that one is unpatched
        _, _, counters, _, keyframe_ns = odometry_ate.__wrapped__('sim_day.mcap', 'tracks')
    inside = np.diff(keyframe_ns) * 1e-9 < BackendConfig().keyframe_min_interval_s - 1e-3
    assert inside.sum() >= 10 and carry.called, counters
    assert inside.sum() == counters['keyframes inside the interval (few landmarks)']


@pytest.mark.parametrize('baseline_m, point_relinearised', [(0.5, False), (0.0, True)])
def test_stereo_points_relinearise_later_than_the_states(baseline_m, point_relinearised):
    # a point from a stereo depth is metres uncertain along its ray: moved 5 cm, it keeps its
    # linearisation point (backend.stereo_point_relinearize_m); a pose moved as far does not,
    # and neither does a single camera's point
    smoother = SlidingWindowSmoother(BrightVOConfig())
    smoother.use_landmarks(LandmarkWindow(np.diag([400.0, 400.0, 1.0]), np.eye(4), baseline_m))
    isam = smoother._new_smoother()
    graph, values = gtsam.NonlinearFactorGraph(), gtsam.Values()
    unit = gtsam.noiseModel.Isotropic.Sigma
    graph.add(gtsam.PriorFactorPose3(X(0), gtsam.Pose3(), unit(6, 1.0)))
    graph.add(gtsam.PriorFactorPoint3(L(0), np.zeros(3), unit(3, 1.0)))
    values.insert(X(0), gtsam.Pose3(gtsam.Rot3(), np.array([0.05, 0.0, 0.0])))
    values.insert(L(0), np.array([0.05, 0.0, 0.0]))
    stamps = gtsam.FixedLagSmootherKeyTimestampMap()
    for key in (X(0), L(0)):
        stamps.insert((key, 0.0))
    isam.update(graph, values, stamps)
    isam.update(gtsam.NonlinearFactorGraph(), gtsam.Values(),
                gtsam.FixedLagSmootherKeyTimestampMap())  # the check comes with an update
    linearised = isam.getLinearizationPoint()
    assert np.linalg.norm(linearised.atPose3(X(0)).translation()) < 1e-6
    assert (np.linalg.norm(linearised.atPoint3(L(0))) < 1e-6) == point_relinearised


@pytest.mark.parametrize('baseline_m', [0.0, 0.5])
def test_the_blow_up_check_reads_the_smoothers_own_position_sigma(baseline_m):
    # one camera publishes its position variance x mono_position_variance_scale; the reset at
    # backend.max_position_sigma_m must come where the smoother's own sigma passes it, the same
    # with one camera as with two
    config = BrightVOConfig()
    scale = config.backend.mono_position_variance_scale
    smoother = SlidingWindowSmoother(config)
    smoother.use_landmarks(LandmarkWindow(np.diag([400.0, 400.0, 1.0]), np.eye(4), baseline_m))
    published = 1.0 if baseline_m else scale
    limit = config.backend.max_position_sigma_m

    def problem(own_sigma_m):
        covariance = np.eye(6) * 1e-4
        covariance[:3, :3] = np.eye(3) * own_sigma_m ** 2 * published
        return smoother.health_problem(StateEstimate(0, np.eye(4), np.zeros(3), covariance))

    assert problem(0.9 * limit) is None
    assert 'blew up' in problem(1.1 * limit)
