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

"""`brightvo simulate`: the written sequence (KITTI layout + IMU + bag) and its lighting."""

import json

from brightvo_core.datasets.rosbag import BagReader
from brightvo_core.datasets.simulator.motion import car_drive
from brightvo_core.datasets.simulator.render import CONDITIONS, Renderer
from brightvo_core.datasets.simulator.sequence import (
    simulate,
    SimulationSpec,
    T_BODY_CAM,
    T_BODY_CAM_RIGHT,
    TOPICS,
)
from brightvo_core.datasets.simulator.world import build_world, GROUND_RES_M
from brightvo_core.errors import DatasetError
from brightvo_core.evaluation.trajectory import read_kitti, read_times
from brightvo_core.types import CameraIntrinsics, ImageFrame, ImuSample
import cv2
import numpy as np
import pytest


@pytest.fixture(scope='module')
def sequence(tmp_path_factory):
    out = tmp_path_factory.mktemp('sim') / 'seq'
    summary = simulate(SimulationSpec('night', duration_s=3.0, seed=4, scale=0.25,
                                      compress=True), out)
    return out, summary


def test_kitti_layout_with_imu_and_stereo(sequence):
    out, summary = sequence
    seq = out / 'sequences' / '00'
    assert summary['frames'] == 30
    assert len(list((seq / 'image_0').glob('*.png'))) == 30
    assert len(list((seq / 'image_1').glob('*.png'))) == 30
    times = read_times(seq / 'times.txt')
    assert times[0] == 0 and np.allclose(np.diff(times), 100_000_000)
    poses = read_kitti(out / 'poses' / '00.txt')
    assert len(poses) == 30 and np.allclose(poses.poses[0], np.eye(4))
    calib = {line.split(':')[0]: np.array(line.split(':')[1].split(), float)
             for line in (seq / 'calib.txt').read_text().splitlines()}
    assert calib['P1'][3] == pytest.approx(-calib['P0'][0] * 0.54)
    imu_rows = [r for r in (seq / 'imu.txt').read_text().splitlines() if not r.startswith('#')]
    assert len(imu_rows) == summary['imu_samples'] == 601
    image = cv2.imread(str(seq / 'image_0' / '000010.png'), cv2.IMREAD_UNCHANGED)
    assert image.shape == (94, 310) and image.dtype == np.uint8
    assert json.loads((out / 'simulation.json').read_text())['spec']['condition'] == 'night'


def test_bag_carries_every_topic_with_the_right_content(sequence):
    out, _ = sequence
    with BagReader(out / 'sim.mcap') as bag:
        topics = bag.topics
        assert topics[TOPICS['imu']][1] >= 580
        assert topics[TOPICS['image'] + '/compressed'][1] == 30
        assert topics[TOPICS['right_image'] + '/compressed'][1] == 30
        assert topics[TOPICS['ground_truth']][1] == 30
        values = {}
        for message in bag.messages():
            values.setdefault(message.topic, []).append(message.value)
    left_info, right_info = (values[TOPICS['camera_info']][0],
                             values[TOPICS['right_camera_info']][0])
    assert isinstance(left_info, CameraIntrinsics) and left_info.baseline_m == 0.0
    assert right_info.baseline_m == pytest.approx(0.54)
    assert left_info.fx == pytest.approx(718.856 * 0.25)
    statics = {(t.parent_frame, t.child_frame): t for t in values[TOPICS['tf_static']][0]}
    np.testing.assert_allclose(statics[('base_link', 'camera_optical')].T_parent_child,
                               T_BODY_CAM, atol=1e-9)
    assert isinstance(values[TOPICS['imu']][0], ImuSample)
    frame = values[TOPICS['image'] + '/compressed'][5]
    assert isinstance(frame, ImageFrame) and frame.image.shape == (94, 310)
    gt = values[TOPICS['ground_truth']]
    assert [g.t_ns for g in gt] == [f.t_ns for f in values[TOPICS['image'] + '/compressed']]


def test_written_frames_equal_frames_rendered_one_by_one(sequence):
    # simulate renders on two threads, two frames ahead; each image must still be the one its
    # frame index and camera give when rendered alone, in any order
    out, _ = sequence
    spec = SimulationSpec('night', duration_s=3.0, seed=4, scale=0.25)
    motion = car_drive(spec.duration_s, seed=spec.seed)
    renderer = Renderer(build_world(motion, spec.seed), spec.intrinsics,
                        CONDITIONS['night'], seed=spec.seed + 2)
    for i, camera, T_body_cam in ((29, 1, T_BODY_CAM_RIGHT), (7, 0, T_BODY_CAM)):
        truth = motion.sample([i / spec.camera_hz])
        T_world_body = truth.T_world_body[0]
        alone = renderer.render(T_world_body @ T_body_cam, T_world_body,
                                float(np.linalg.norm(truth.velocity_world_m_s[0])), (i, camera))
        written = cv2.imread(str(out / 'sequences' / '00' / f'image_{camera}' / f'{i:06d}.png'),
                             cv2.IMREAD_UNCHANGED)
        np.testing.assert_array_equal(written, alone)


def test_existing_output_is_refused(sequence):
    out, _ = sequence
    with pytest.raises(DatasetError, match='exists already'):
        simulate(SimulationSpec(duration_s=1.0, scale=0.1), out)
    with pytest.raises(DatasetError, match='unknown condition'):
        SimulationSpec(condition='fog').validate()


@pytest.fixture(scope='module')
def scene():
    motion = car_drive(20.0, seed=2)
    world = build_world(motion, seed=2)
    intrinsics = CameraIntrinsics(310, 94, 179.7, 179.7, 151.8, 46.3)
    sample = motion.sample([12.0])
    T_world_body = sample.T_world_body[0]
    speed = float(np.linalg.norm(sample.velocity_world_m_s[0]))
    return world, intrinsics, T_world_body, speed


def render(scene, condition, seed=0):
    world, intrinsics, T_world_body, speed = scene
    renderer = Renderer(world, intrinsics, CONDITIONS[condition], seed=seed)
    return renderer.render(T_world_body @ T_BODY_CAM, T_world_body, speed)


def test_rendering_is_deterministic_for_a_seed(scene):
    np.testing.assert_array_equal(render(scene, 'rain', 3), render(scene, 'rain', 3))
    assert not np.array_equal(render(scene, 'rain', 3), render(scene, 'rain', 4))


def test_noise_and_rain_follow_the_noise_key_not_the_call_order(scene):
    world, intrinsics, T_world_body, speed = scene
    renderer = Renderer(world, intrinsics, CONDITIONS['rain'], seed=3)

    def frame(key):
        return renderer.render(T_world_body @ T_BODY_CAM, T_world_body, speed, key)

    first = frame((5, 0))
    frame((6, 0))
    np.testing.assert_array_equal(frame((5, 0)), first)
    other = frame((5, 1)).astype(float)
    # another key: new noise and rain streaks over the same scene
    assert 0 < np.abs(other - first).mean() < 0.1 * first.mean()


def road_to_sky_ratio(img):
    h, w = img.shape
    return img[2 * h // 3:, w // 3: 2 * w // 3].mean() / max(img[: h // 3].mean(), 1.0)


def relative_noise(img):
    return np.abs(img - cv2.GaussianBlur(img, (5, 5), 0)).mean() / max(img.mean(), 1.0)


def test_midnight_is_a_dark_frame_not_a_dimmed_day(scene):
    day = render(scene, 'day').astype(float)
    midnight = render(scene, 'midnight').astype(float)
    assert midnight.mean() < 0.35 * day.mean()
    # the headlights light the road ahead, the rest falls to the noise floor: the bottom
    # centre is far brighter than the top, unlike by day
    assert road_to_sky_ratio(midnight) > 3.0 * road_to_sky_ratio(day)
    # and its noise is much stronger relative to its signal
    assert relative_noise(midnight) > 2 * relative_noise(day)


def test_conditions_get_darker_in_order(scene):
    means = {c: render(scene, c).mean() for c in ('day', 'dusk', 'night', 'midnight')}
    assert means['day'] > means['dusk'] > means['midnight']
    assert means['night'] > means['midnight']


def test_streets_do_not_all_start_on_the_same_dash_and_lamp_post():
    # The same drive in two worlds: the centre line's dashes and the street lights fall
    # elsewhere relative to the start, so no picture is shared by the start of every drive.
    motion = car_drive(20.0, seed=2)
    start = motion.sample([0.0]).T_world_body[0]
    ahead = start[:2, 3] + np.outer(np.arange(0.0, 9.0, 0.1), start[:2, 0])  # 9 m: one dash period

    def centre_line(world):
        texel = np.round((ahead - world.ground_origin_xy) / GROUND_RES_M).astype(int)
        return world.ground[texel[:, 1], texel[:, 0]] > 0.6  # paint, not asphalt

    def nearest_lamp(world):
        return np.min(np.linalg.norm(world.lights_xyz[:, :2] - start[:2, 3], axis=1))

    worlds = [build_world(motion, seed) for seed in (2, 3, 4)]
    dashes = [centre_line(w) for w in worlds]
    assert all(d.any() and not d.all() for d in dashes)  # a dash and a gap in each 9 m
    assert not np.array_equal(dashes[0], dashes[1]) and not np.array_equal(dashes[1], dashes[2])
    lamps = [nearest_lamp(w) for w in worlds]
    assert np.ptp(lamps) > 1.0
