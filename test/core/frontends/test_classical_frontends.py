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

"""The classical front ends on rendered frame pairs with exact ground truth."""

from brightvo_core.datasets.simulator.motion import car_drive
from brightvo_core.datasets.simulator.render import CONDITIONS, Renderer
from brightvo_core.datasets.simulator.sequence import (
    STEREO_BASELINE_M,
    T_BODY_CAM,
    T_BODY_CAM_RIGHT,
)
from brightvo_core.datasets.simulator.world import build_world
from brightvo_core.frontends.geometric import GeometricFrontend
from brightvo_core.frontends.stereo import StereoFrontend
from brightvo_core.geometry import invert_transform, rotation_angle_rad
from brightvo_core.types import CameraIntrinsics, ImageFrame
import numpy as np
import pytest

INTRINSICS = CameraIntrinsics(620, 188, 359.428, 359.428, 303.5964, 92.60785)
S = 1_000_000_000


@pytest.fixture(scope='module')
def drive():
    motion = car_drive(30.0, seed=2)
    return motion, build_world(motion, seed=2)


def frames_at(drive, t_s, condition='day', seed=0):
    motion, world = drive
    renderer = Renderer(world, INTRINSICS, CONDITIONS[condition], seed=seed)
    out = []
    for t in t_s:
        s = motion.sample([t])
        T_wb, speed = s.T_world_body[0], float(np.linalg.norm(s.velocity_world_m_s[0]))
        left = renderer.render(T_wb @ T_BODY_CAM, T_wb, speed)
        right = renderer.render(T_wb @ T_BODY_CAM_RIGHT, T_wb, speed)
        out.append((ImageFrame(int(t * S), left, right=right), T_wb))
    return out


def true_camera_motion(a, b):
    return invert_transform(a @ T_BODY_CAM) @ (b @ T_BODY_CAM)


def moving_time(drive, min_speed=5.0):
    motion, _ = drive
    t = np.arange(3.0, 29.0, 0.5)
    speed = np.linalg.norm(motion.sample(t).velocity_world_m_s, axis=1)
    return float(t[np.argmax(speed > min_speed)])


@pytest.mark.parametrize('condition', ['day', 'night'])
def test_stereo_gives_metric_motion(drive, condition):
    t0 = moving_time(drive)
    (f0, T0), (f1, T1) = frames_at(drive, [t0, t0 + 0.1], condition)
    result = StereoFrontend(INTRINSICS, STEREO_BASELINE_M).estimate(f0, f1)
    truth = true_camera_motion(T0, T1)
    assert result is not None and result.metric
    assert np.linalg.norm(result.T_cprev_ccur[:3, 3] - truth[:3, 3]) < 0.05
    angle = rotation_angle_rad(result.T_cprev_ccur[:3, :3].T @ truth[:3, :3])
    assert np.degrees(angle) < 0.2
    cov = result.covariance_rot_trans
    assert np.all(np.linalg.eigvalsh(cov) > 0)


@pytest.mark.parametrize('offset_s', [0.0, 3.0, 7.0])
def test_monocular_gives_rotation_and_direction_by_day(drive, offset_s):
    # the classical front end issue's bar: rotation error < 0.1 deg, direction < 2 deg
    t0 = moving_time(drive) + offset_s
    (f0, T0), (f1, T1) = frames_at(drive, [t0, t0 + 0.1])
    result = GeometricFrontend(INTRINSICS).estimate(f0, f1)
    truth = true_camera_motion(T0, T1)
    assert result is not None and not result.metric
    assert np.linalg.norm(result.T_cprev_ccur[:3, 3]) == pytest.approx(1.0)
    direction = truth[:3, 3] / np.linalg.norm(truth[:3, 3])
    assert np.degrees(np.arccos(np.clip(result.T_cprev_ccur[:3, 3] @ direction, -1, 1))) < 2.0
    angle = rotation_angle_rad(result.T_cprev_ccur[:3, :3].T @ truth[:3, :3])
    assert np.degrees(angle) < 0.1


def test_standing_still_reports_no_translation_instead_of_a_wild_pose(drive):
    (f0, _), (f1, _) = frames_at(drive, [0.5, 0.6])  # the drive starts standing still
    result = GeometricFrontend(INTRINSICS).estimate(f0, f1)
    assert result is not None and result.metric
    np.testing.assert_allclose(result.T_cprev_ccur[:3, 3], 0.0)
    assert rotation_angle_rad(result.T_cprev_ccur[:3, :3]) < np.radians(0.1)
    assert np.sqrt(result.covariance_rot_trans[3, 3]) < 0.05  # the flow bounds the motion


def test_darkness_inflates_the_covariance(drive):
    t0 = moving_time(drive)
    day = frames_at(drive, [t0, t0 + 0.1], 'day')
    dark = frames_at(drive, [t0, t0 + 0.1], 'midnight')
    stereo = StereoFrontend(INTRINSICS, STEREO_BASELINE_M)
    a = stereo.estimate(day[0][0], day[1][0])
    b = StereoFrontend(INTRINSICS, STEREO_BASELINE_M).estimate(dark[0][0], dark[1][0])
    if b is not None:  # too dark to track at all is also an honest answer
        assert b.covariance_rot_trans[0, 0] > 2 * a.covariance_rot_trans[0, 0]


def test_featureless_frames_give_no_estimate():
    flat = np.full((188, 620), 30, np.uint8)
    blank = ImageFrame(0, flat, right=flat)
    later = ImageFrame(S // 10, blank.image, right=blank.right)
    assert GeometricFrontend(INTRINSICS).estimate(blank, later) is None
    assert StereoFrontend(INTRINSICS, 0.5).estimate(blank, later) is None
    assert StereoFrontend(INTRINSICS, 0.5).estimate(ImageFrame(0, blank.image), later) is None
