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

"""The feature tracker on real frames: EuRoC (a hovering MAV, a lens) and KITTI 01 (highway)."""

import itertools
from pathlib import Path

from brightvo_core.camera import stereo_cameras
from brightvo_core.tracking import FeatureTracker, TrackerConfig
from conftest import shared_path
import numpy as np
import pytest


def euroc():
    from brightvo_core.datasets.euroc import EurocSequence

    return EurocSequence(shared_path('euroc_V1_01_micro', 'mav0'))


def kitti():
    from brightvo_core.datasets.kitti import KittiSequence

    return KittiSequence(shared_path('kitti_odometry_head', 'dataset'), '01')


def stereo_tracker(sequence, config=None):
    left, right, _ = stereo_cameras(sequence.intrinsics, sequence.right_intrinsics)
    return FeatureTracker(left, right, config)


def run(tracker, sequence, n=None):
    return [tracker.track(left.with_right(right.image))
            for left, right in itertools.islice(sequence.frames(), n)]


def test_tracks_keep_their_ids_over_the_whole_euroc_snippet():
    sequence = euroc()
    frames = run(stereo_tracker(sequence), sequence)
    last = frames[-1]
    assert len(np.unique(last.ids)) == len(last)
    # the MAV hovers: nearly every corner of the first frame is still followed 94 frames on
    survivors = np.isin(frames[0].ids, last.ids).mean()
    assert survivors > 0.8, survivors
    assert np.median(last.ages) == len(frames) - 1
    # an id never comes back once its track ended, and ages count frames
    for previous, current in itertools.pairwise(frames):
        old = np.isin(current.ids, previous.ids)
        assert np.all(current.ages[~old] == 0)
        prev_age = dict(zip(previous.ids.tolist(), previous.ages.tolist(), strict=True))
        assert all(prev_age[i] + 1 == a for i, a in zip(current.ids[old].tolist(),
                                                        current.ages[old].tolist(),
                                                        strict=True))


def test_stereo_matches_lie_on_the_rectified_row_at_room_depths():
    sequence = euroc()
    left, right, baseline = stereo_cameras(sequence.intrinsics, sequence.right_intrinsics)
    frame = run(FeatureTracker(left, right), sequence, 1)[0]
    assert frame.stereo.mean() > 0.4, frame.counts
    depth = left.fx * baseline / (frame.points[frame.stereo, 0] - frame.right_x[frame.stereo])
    # V1_01 is a 8 x 8 m room seen from its middle
    assert np.percentile(depth, 10) > 0.5 and np.percentile(depth, 90) < 12.0, depth


def test_redetection_keeps_the_grid_filled_on_a_highway():
    sequence = kitti()
    config = TrackerConfig()
    frames = run(stereo_tracker(sequence, config), sequence, 30)
    h, w = sequence.intrinsics.height, sequence.intrinsics.width
    for frame in frames[1:]:
        assert len(frame) >= 0.7 * config.max_features, frame.counts
        rows = (frame.raw[:, 1] * config.grid_rows / h).astype(int)
        cols = (frame.raw[:, 0] * config.grid_cols / w).astype(int)
        cells = len(set(zip(rows.tolist(), cols.tolist(), strict=True)))
        assert cells >= 0.75 * config.grid_rows * config.grid_cols, cells
    # forward motion at 10 Hz: tracks live for several frames, new ones replace the lost
    assert np.mean([f.ages.mean() for f in frames[10:]]) > 2.0
    assert sum(f.counts['new'] for f in frames[1:]) > 0


def test_points_that_break_the_epipolar_geometry_are_dropped():
    """A patch of the second frame shifted 8 px down moves like nothing in a rigid scene."""
    from brightvo_core.types import ImageFrame

    sequence = kitti()
    (first, _), (second, _) = itertools.islice(sequence.frames(), 2)
    camera = stereo_cameras(sequence.intrinsics, sequence.right_intrinsics)[0]
    image = second.image.copy()
    y0, y1, x0, x1 = 120, 300, 40, 400
    image[y0 + 8:y1, x0:x1] = second.image[y0:y1 - 8, x0:x1]
    shifted = ImageFrame(second.t_ns, image, second.encoding, second.frame_id)

    def kept(frame):
        tracker = FeatureTracker(camera)
        start = tracker.track(first)
        after = tracker.track(frame)
        return start, np.isin(start.ids, after.ids), after.counts

    start, plain, _ = kept(second)
    _, broken, counts = kept(shifted)
    inside = ((start.raw[:, 0] > x0 + 25) & (start.raw[:, 0] < x1 - 25)
              & (start.raw[:, 1] > y0 + 25) & (start.raw[:, 1] < y1 - 25))
    outside = ((start.raw[:, 0] > x1 + 25) | (start.raw[:, 1] > y1 + 25)
               | (start.raw[:, 1] < y0 - 25))
    assert inside.sum() >= 10 and outside.sum() >= 50
    # KITTI 01 is a highway at 10 Hz: even the real pair keeps under half of its tracks
    assert plain[inside].mean() > 0.3, plain[inside].mean()
    assert broken[inside].mean() < 0.1, (broken[inside].mean(), counts)
    assert broken[outside].mean() > plain[outside].mean() - 0.1, counts
    assert counts['epipolar'] > 0


def test_reset_starts_new_tracks_with_new_ids():
    sequence = euroc()
    tracker = stereo_tracker(sequence)
    frames = list(itertools.islice(sequence.frames(), 2))
    before = tracker.track(frames[0][0].with_right(frames[0][1].image))
    tracker.reset()
    after = tracker.track(frames[1][0].with_right(frames[1][1].image))
    assert not np.isin(after.ids, before.ids).any()
    assert np.all(after.ages == 0)


@pytest.mark.parametrize('dtype', ['uint16', 'rgb'])
def test_sixteen_bit_and_colour_images_are_tracked_like_grey(dtype):
    from brightvo_core.types import ImageFrame

    sequence = kitti()
    pairs = list(itertools.islice(sequence.frames(), 2))
    camera = stereo_cameras(sequence.intrinsics, sequence.right_intrinsics)[0]

    def converted(frame):
        if dtype == 'uint16':
            return ImageFrame(frame.t_ns, frame.image.astype(np.uint16) << 8, 'mono16')
        return ImageFrame(frame.t_ns, np.repeat(frame.image[..., None], 3, axis=2), 'rgb8')

    plain, other = FeatureTracker(camera), FeatureTracker(camera)
    a = [plain.track(left) for left, _ in pairs][-1]
    b = [other.track(converted(left)) for left, _ in pairs][-1]
    assert len(b) == len(a)
    assert np.abs(a.raw - b.raw).max() < 0.5


def test_a_degenerate_night_frame_does_not_stop_tracking():
    """Frame 132 of the sample night drive made MAGSAC assert inside findFundamentalMat."""
    from brightvo_core.camera import Camera
    from brightvo_core.datasets.messages import camera_info_from_msg, compressed_image_from_msg
    from brightvo_core.datasets.rosbag import BagReader

    bag = Path(__file__).resolve().parents[2] / 'bags' / 'sim_night.mcap'
    with BagReader(bag) as reader:
        info = next(reader.raw_messages(['/camera/camera_info']))
        tracker = FeatureTracker(Camera(camera_info_from_msg(reader.deserialize(info[3],
                                                                                info[1]))))
        frames = [tracker.track(compressed_image_from_msg(reader.deserialize(raw, msgtype)))
                  for _, msgtype, _, raw in itertools.islice(
                      reader.raw_messages(['/camera/image_raw/compressed']), 140)]
    assert len(frames) == 140
    assert min(len(f) for f in frames[120:]) > 50


def test_sensor_noise_alone_gives_no_corners():
    """
    With the noise floor, a frame of the sensor's noise alone starts no tracks.

    Texture under the same noise does. Without the floor the relative quality level picks the
    strongest noise: 250 corners, some of whose tracks pass forward-backward and RANSAC by
    chance.
    """
    from brightvo_core.types import CameraIntrinsics, ImageFrame
    import cv2

    camera = CameraIntrinsics(620, 188, 230.0, 230.0, 310.0, 94.0)
    rng = np.random.default_rng(2)
    noise = [rng.normal(0, 10, (188, 620)) for _ in range(2)]
    texture = cv2.GaussianBlur(rng.uniform(0, 255, (188, 620)), (0, 0), 3) * 2 - 100

    def tracked(config, background):
        tracker = FeatureTracker(camera, config=config)
        frames = [ImageFrame(i * 100_000_000,
                             np.clip(20 + background + n, 0, 255).astype(np.uint8))
                  for i, n in enumerate(noise)]
        return [len(tracker.track(f)) for f in frames]

    floor = TrackerConfig(noise_floor=0.0015)
    assert tracked(floor, 0.0) == [0, 0]
    assert min(tracked(None, 0.0)) > 200  # the default: off (TrackerConfig says why)
    assert min(tracked(floor, texture)) > 100


@pytest.mark.parametrize('axis', [(0.0, 1.0, 0.0), (0.3, 1.0, 0.2)], ids=['pan', 'tilted'])
def test_a_fast_turn_is_followed_from_the_gyros_guess(axis):
    """
    A real EuRoC frame turned by 0.12 rad through its lens (55 px at the centre) in a frame.

    From the gyro's turn KLT starts beside each track's new place and finds it; from the old
    place it loses many (measured: 88 / 78 % of the corners that stay in view found within
    1 px with the guess, 62 / 54 % without; a pure turn leaves the epipolar check
    ill-posed, which costs some of either).
    """
    from brightvo_core.camera import Camera
    from brightvo_core.geometry import so3_exp
    from brightvo_core.types import ImageFrame
    import cv2

    sequence = euroc()
    first = next(iter(sequence.frames()))
    first = first[0] if isinstance(first, tuple) else first
    camera = Camera(sequence.intrinsics)
    R = so3_exp(0.12 * np.asarray(axis) / np.linalg.norm(axis))  # R_prev_cur
    h, w = first.image.shape[:2]
    v, u = np.mgrid[0:h, 0:w]
    source = camera.rotated(np.column_stack([u.ravel(), v.ravel()]), R.T)
    source = source.astype(np.float32).reshape(h, w, 2)
    second = ImageFrame(first.t_ns + 50_000_000,
                        cv2.remap(first.image, source[..., 0], source[..., 1], cv2.INTER_LINEAR),
                        first.encoding, first.frame_id)

    def found(turn):
        tracker = FeatureTracker(camera)
        before = tracker.track(first)
        after = tracker.track(second, turn)
        truth = camera.rotated(before.raw, R)
        in_view = ((truth[:, 0] > 15) & (truth[:, 0] < w - 15) & (truth[:, 1] > 15)
                   & (truth[:, 1] < h - 15))
        _, i0, i1 = np.intersect1d(before.ids, after.ids, return_indices=True)
        close = np.linalg.norm(after.raw[i1] - truth[i0], axis=1) < 1.0
        return close.sum() / in_view.sum()

    guided, unguided = found(R), found(None)
    assert guided > 0.7, guided
    assert unguided < guided - 0.15, (guided, unguided)


def test_the_pipeline_hands_the_tracks_the_gyros_turn_of_the_camera():
    """
    Each frame's turn since the one before, from the IMU into the camera's axes.

    Against the sample day bag's true camera rotations: what is left is the gyro's bias and
    noise (measured: at most 0.001 rad, against turns of up to 0.06 rad a frame).
    """
    from unittest import mock

    from brightvo_core import runner
    from brightvo_core.config import load_config
    from brightvo_core.frontends.tracks import TrackFrontend
    from brightvo_core.geometry import rotation_angle_rad

    root = Path(__file__).resolve().parents[2]
    bag = root / 'bags' / 'sim_day.mcap'
    config = runner.bag_extrinsics(bag, load_config(root / 'config' / 'sim.yaml'))
    turns = []
    expect = TrackFrontend.expect_rotation

    def recorded(self, t_prev_ns, t_cur_ns, R_prev_cur):
        turns.append((t_prev_ns, t_cur_ns, R_prev_cur))
        return expect(self, t_prev_ns, t_cur_ns, R_prev_cur)

    with mock.patch.object(TrackFrontend, 'expect_rotation', recorded):
        result = runner.run_pass(bag, config, runner.make_frontend('tracks', bag, config,
                                                                   mono=True))
    T_world_cam = {s.t_ns: s.T_world_body @ config.extrinsics.T_body_cam
                   for s in result.ground_truth}
    errors, angles = [], []
    for t0, t1, R in turns:
        true = T_world_cam[t0][:3, :3].T @ T_world_cam[t1][:3, :3]
        errors.append(rotation_angle_rad(true.T @ R))
        angles.append(rotation_angle_rad(true))
    assert len(turns) >= result.counters['frames'] - 2
    assert max(errors) < 0.002 and max(angles) > 0.04, (max(errors), max(angles))


def seed_8_at_speed(condition):
    """Seed 8's 60 s drive, frames 160-199 (9.5 m/s), with the true depth of each pixel."""
    from brightvo_core.datasets.simulator.sequence import frames_with_depth, SimulationSpec

    spec = SimulationSpec(condition, 60.0, 8, 0.5)
    return spec.intrinsics, list(frames_with_depth(spec, 160, 40))


def errors_against_truth(drive, **config):
    """Track ``drive`` (from seed_8_at_speed) with these TrackerConfig fields; the errors."""
    import dataclasses

    from brightvo_core.camera import Camera
    from brightvo_core.datasets.simulator.render import PIXEL_CENTRE
    from brightvo_core.evaluation.track_accuracy import track_errors

    intrinsics, frames = drive
    tracker = FeatureTracker(Camera(intrinsics),
                             config=dataclasses.replace(TrackerConfig(), **config))
    return track_errors(tracker, frames, intrinsics.K, PIXEL_CENTRE)


def test_tracks_do_not_lag_behind_looming_texture_at_speed():
    """
    Against the simulator's true geometry, a day drive at 9.5 m/s (seed 8, frames 160-199).

    A wide KLT window takes in the corner's surroundings, which loom otherwise, and its tracks
    lag towards the image centre (measured: median radial error of tracks 2-15 frames old
    -0.95 px with a 31 px window, -0.41 px with 21, -0.20 px with the default 15): a flow
    too short, which one camera read as a slower car. TrackerConfig.lk_window_px says more.
    """
    drive = seed_8_at_speed('day')

    def lag(window):
        errors = errors_against_truth(drive, lk_window_px=window)
        aged = (errors.ages >= 2) & (errors.ages < 16)
        assert aged.sum() > 500
        return (float(np.median(errors.radial_px[aged])),
                float(np.median(np.linalg.norm(errors.offsets_px[aged], axis=1))))

    (default, default_error), (wide, wide_error) = lag(TrackerConfig().lk_window_px), lag(31)
    assert default > -0.3, default
    assert wide < -0.6, wide  # the check sees a lag where there is one
    assert default_error < wide_error, (default_error, wide_error)


def test_at_night_the_global_stretch_drags_fresh_tracks_less_than_clahe():
    """
    Against the simulator's true geometry, the night drive at 9.5 m/s (seed 8, frames 160-199).

    CLAHE maps each tile by its own histogram, a mapping fixed to the image while the scene
    moves through it: the tracks one frame old fall short along the ray from the image centre
    (measured: median -0.53 px on CLAHE's image, -0.36 px on the global equalisation; before
    session 35 placed the street's dashes per seed, -0.49 / -0.27). Tracks 2-15 frames old
    are less short on the global one (-0.72 / -0.60 px) but err more (1.9 / 2.2 px), and by
    day the global one is worse (-0.10 / -0.14 px): TrackerConfig.enhancement says what the
    ATE made of it.
    """
    drive = seed_8_at_speed('night')

    def lag(enhancement):
        errors = errors_against_truth(drive, enhancement=enhancement)
        fresh = errors.ages == 1
        assert fresh.sum() > 400
        return float(np.median(errors.radial_px[fresh]))

    clahe, global_ = lag('clahe'), lag('global')
    assert clahe < -0.4, clahe
    assert global_ > -0.45 and global_ - clahe > 0.1, (global_, clahe)


def test_at_night_tracks_on_the_normalised_image_keep_their_flow():
    """
    Against the simulator's true geometry, the night drive at 9.5 m/s (seed 8, frames 160-199).

    CLAHE's mapping is fixed to the image: where the flow is large (near the car, in the
    headlights) KLT holds tracks near where they were, a flow too short along the epipolar
    line, where no check sees it. Measured: tracks one frame old that kept less than half of
    their true flow 14.9 % on CLAHE, 2.5 % on the normalised image; tracks 8-15 frames old,
    median error along the ray from the image centre -1.12 / -0.87 px (before session 35
    placed the street's dashes per seed: 13.5 / 2.4 % and -1.87 / -1.02 px).
    """
    drive = seed_8_at_speed('night')

    def measured(enhancement):
        errors = errors_against_truth(drive, enhancement=enhancement)
        fresh, aged = errors.ages == 1, (errors.ages >= 8) & (errors.ages < 16)
        assert fresh.sum() > 400 and aged.sum() > 200
        return float(np.mean(errors.short()[fresh])), float(np.median(errors.radial_px[aged]))

    (clahe_short, clahe_lag), (short, lag) = measured('clahe'), measured('normalised')
    assert clahe_short > 0.08, clahe_short  # the check sees tracks held back where they are
    assert short < 0.05, short
    assert clahe_lag < -1.0 and lag > clahe_lag + 0.15, (clahe_lag, lag)


def test_the_normalised_image_moves_with_the_scene_and_evens_out_the_light():
    """
    The normalised image of a scene shifted by 16 px is the shifted image; light evens out.

    CLAHE's tiles map the shifted scene otherwise. Texture under light that falls off across
    the image comes out with one contrast throughout.
    """
    from brightvo_core.tracking import ImageEnhancer
    import cv2

    rng = np.random.default_rng(5)
    texture = cv2.GaussianBlur(rng.uniform(0, 255, (160, 240)), (0, 0), 2)
    texture = 128 + 60 * (texture - texture.mean()) / texture.std()
    light = np.linspace(0.2, 1.0, 240)
    image = np.clip(texture * light, 0, 255).astype(np.uint8)
    shifted = np.roll(image, 16, axis=1)
    inside = np.s_[40:-40, 56:-40]  # away from the borders and the wrapped strip

    def moved(enhancer):
        a, b = enhancer(image), enhancer(shifted)
        return np.abs(np.roll(a, 16, axis=1)[inside].astype(int) - b[inside]).max()

    assert moved(ImageEnhancer('normalised')) <= 1
    assert moved(ImageEnhancer('clahe')) > 10

    def contrast(values):  # texture's, without the light's slow change: (dim strip, lit)
        detail = values - cv2.GaussianBlur(values, (0, 0), 6)
        return detail[20:-20, 20:60].std(), detail[20:-20, -60:-20].std()

    raw_dim, raw_lit = contrast(image.astype(float))
    dim, lit = contrast(ImageEnhancer('normalised')(image).astype(float))
    assert raw_lit > 2.5 * raw_dim, (raw_dim, raw_lit)
    assert 0.8 < dim / lit < 1.25, (dim, lit)


def test_the_global_stretch_is_one_mapping_and_two_cameras_track_on_it():
    from brightvo_core.camera import Camera
    from brightvo_core.errors import ConfigError
    from brightvo_core.tracking import ImageEnhancer
    from brightvo_core.types import CameraIntrinsics
    import cv2

    rng = np.random.default_rng(4)
    texture = cv2.GaussianBlur(rng.uniform(0, 255, (120, 160)), (0, 0), 2)
    image = np.clip(texture * np.linspace(0.2, 1.0, 160), 0, 255).astype(np.uint8)
    blurred = cv2.GaussianBlur(image, (3, 3), 0)

    def values_per_grey(enhanced):
        return max(len(np.unique(enhanced[blurred == g])) for g in np.unique(blurred))

    assert values_per_grey(ImageEnhancer('global')(image)) == 1
    assert values_per_grey(ImageEnhancer()(image)) > 5  # CLAHE: by where the grey lies

    camera = Camera(CameraIntrinsics(160, 120, 100.0, 100.0, 80.0, 60.0))
    assert FeatureTracker(camera).enhancement == 'clahe'
    assert FeatureTracker(camera, camera).enhancement == 'global'
    assert FeatureTracker(camera, camera, TrackerConfig(enhancement='clahe')).enhancement \
        == 'clahe'
    with pytest.raises(ConfigError, match='enhancement'):
        FeatureTracker(camera, config=TrackerConfig(enhancement='gamma'))
