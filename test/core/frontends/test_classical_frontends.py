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

import dataclasses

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
RIGHT = dataclasses.replace(INTRINSICS, frame_id='right', baseline_m=STEREO_BASELINE_M)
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
    result = StereoFrontend(INTRINSICS, RIGHT).estimate(f0, f1)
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
    stereo = StereoFrontend(INTRINSICS, RIGHT)
    a = stereo.estimate(day[0][0], day[1][0])
    b = StereoFrontend(INTRINSICS, RIGHT).estimate(dark[0][0], dark[1][0])
    if b is not None:  # too dark to track at all is also an honest answer
        assert b.covariance_rot_trans[0, 0] > 2 * a.covariance_rot_trans[0, 0]


def test_featureless_frames_give_no_estimate():
    flat = np.full((188, 620), 30, np.uint8)
    blank = ImageFrame(0, flat, right=flat)
    later = ImageFrame(S // 10, blank.image, right=blank.right)
    assert GeometricFrontend(INTRINSICS).estimate(blank, later) is None
    assert StereoFrontend(INTRINSICS, RIGHT).estimate(blank, later) is None
    assert StereoFrontend(INTRINSICS, RIGHT).estimate(ImageFrame(0, blank.image), later) is None


def test_lens_distortion_is_undone_and_that_matters(drive):
    # simulate's --distortion fault (plumb_bob, barrel as EuRoC's k1 -0.28): both front ends
    # take the lens from the intrinsics; the same frames read as pinhole are worse
    lens = dataclasses.replace(INTRINSICS, distortion=(-0.25, 0.06, 0.0005, -0.0003, 0.0))
    motion, world = drive
    renderer = Renderer(world, lens, CONDITIONS['day'], seed=0)
    t0 = moving_time(drive)
    frames = []
    for t in (t0, t0 + 0.1):
        s = motion.sample([t])
        T_wb, speed = s.T_world_body[0], float(np.linalg.norm(s.velocity_world_m_s[0]))
        frames.append((ImageFrame(int(t * S), renderer.render(T_wb @ T_BODY_CAM, T_wb, speed),
                                  right=renderer.render(T_wb @ T_BODY_CAM_RIGHT, T_wb, speed)),
                       T_wb))
    truth = true_camera_motion(frames[0][1], frames[1][1])
    direction = truth[:3, 3] / np.linalg.norm(truth[:3, 3])

    def errors(left, right):
        stereo = StereoFrontend(left, right).estimate(frames[0][0], frames[1][0])
        mono = GeometricFrontend(left).estimate(frames[0][0], frames[1][0])
        t_err = (np.linalg.norm(stereo.T_cprev_ccur[:3, 3] - truth[:3, 3])
                 if stereo is not None else np.inf)
        d_err = (np.degrees(np.arccos(np.clip(mono.T_cprev_ccur[:3, 3] @ direction, -1, 1)))
                 if mono is not None and not mono.metric else np.inf)
        r_err = np.degrees(rotation_angle_rad(mono.T_cprev_ccur[:3, :3].T @ truth[:3, :3]))
        return t_err, d_err, r_err

    handled = errors(lens, dataclasses.replace(RIGHT, distortion=lens.distortion))
    ignored = errors(INTRINSICS, RIGHT)
    assert handled[0] < 0.05 and handled[1] < 2.0 and handled[2] < 0.1, handled
    # measured: stereo 1.1 cm handled, 4.6 cm ignored (depth off at the image edges); a
    # straight forward pair's monocular direction and rotation hardly feel a radial lens
    # (the epipole sits near its centre) - over a drive it shows (test_run)
    assert ignored[0] > 3 * handled[0], (handled, ignored)
