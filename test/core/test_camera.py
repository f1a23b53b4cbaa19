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

"""Camera models against OpenCV's forward projection: points, images, stereo rectification."""

import dataclasses

from brightvo_core.camera import Camera, lens_model, rectify_stereo, stereo_cameras
from brightvo_core.errors import DatasetError
from brightvo_core.geometry import make_transform, so3_exp
from brightvo_core.types import CameraIntrinsics, RelativePose
import cv2
import numpy as np
import pytest

# EuRoC cam0 and cam1 (sensor.yaml): strong barrel distortion, a pair that is not rectified
EUROC_CAM0 = CameraIntrinsics(752, 480, 458.654, 457.296, 367.215, 248.375, 'radtan',
                              (-0.28340811, 0.07395907, 0.00019359, 1.76187114e-05), 'cam0')
EUROC_CAM1 = CameraIntrinsics(752, 480, 457.587, 456.134, 379.999, 255.238, 'radtan',
                              (-0.28368365, 0.07451284, -0.00010473, -3.55590700e-05), 'cam1')
T_BS0 = np.array([[0.0148655429818, -0.999880929698, 0.00414029679422, -0.0216401454975],
                  [0.999557249008, 0.0149672133247, 0.025715529948, -0.064676986768],
                  [-0.0257744366974, 0.00375618835797, 0.999660727178, 0.00981073058949],
                  [0, 0, 0, 1.0]])
T_BS1 = np.array([[0.0125552670891, -0.999755099723, 0.0182237714554, -0.0198435579556],
                  [0.999598781151, 0.0130119051815, 0.0251588363115, 0.0453689425024],
                  [-0.0253898008918, 0.0179005838253, 0.999517347078, 0.00786212447038],
                  [0, 0, 0, 1.0]])
FISHEYE = CameraIntrinsics(640, 480, 280.0, 280.0, 320.0, 240.0, 'equidistant',
                           (-0.01, 0.05, -0.06, 0.02), 'fisheye')


def scene_points(n=300, seed=0):
    rng = np.random.default_rng(seed)
    return np.stack([rng.uniform(-3, 3, n), rng.uniform(-2, 2, n), rng.uniform(2, 8, n)], axis=1)


def project(intrinsics, points, T_cam_points=None):
    """Raw (distorted) pixels of 3-D points, by OpenCV's forward model."""
    T_cam_points = np.eye(4) if T_cam_points is None else T_cam_points
    R, t = T_cam_points[:3, :3], T_cam_points[:3, 3]
    rvec, _ = cv2.Rodrigues(R)
    D = np.array(intrinsics.distortion)
    if lens_model(intrinsics) == 'fisheye':
        px, _ = cv2.fisheye.projectPoints(points.reshape(-1, 1, 3), rvec, t, intrinsics.K, D)
    else:
        px, _ = cv2.projectPoints(points, rvec, t, intrinsics.K, D)
    px = px.reshape(-1, 2)
    inside = ((px[:, 0] >= 0) & (px[:, 0] < intrinsics.width) & (px[:, 1] >= 0)
              & (px[:, 1] < intrinsics.height))
    return px, inside


@pytest.mark.parametrize('intrinsics', [EUROC_CAM0, FISHEYE], ids=['radtan', 'equidistant'])
def test_undistorted_points_are_the_pinhole_projection(intrinsics):
    points = scene_points()
    raw, inside = project(intrinsics, points)
    camera = Camera(intrinsics)
    ideal = (points[:, :2] / points[:, 2:]) @ intrinsics.K[:2, :2].T + intrinsics.K[:2, 2]
    error = np.linalg.norm(camera.undistort(raw[inside]) - ideal[inside], axis=1)
    assert inside.sum() > 100 and error.max() < 0.01, error.max()
    # the distortion is not small: leaving it in would be pixels off
    assert np.linalg.norm(raw[inside] - ideal[inside], axis=1).max() > 20


PINHOLE = CameraIntrinsics(640, 480, 400.0, 400.0, 320.0, 240.0)


@pytest.mark.parametrize('intrinsics', [EUROC_CAM0, FISHEYE, PINHOLE],
                         ids=['radtan', 'equidistant', 'pinhole'])
def test_a_turn_moves_far_points_where_the_lens_puts_them(intrinsics):
    """Camera.rotated (KLT's guess from the gyro) against OpenCV's forward model."""
    points = scene_points(seed=4) * 1e4  # far: a turn alone moves them
    R_prev_cur = so3_exp([0.02, -0.06, 0.03])
    before, seen = project(intrinsics, points)
    after, still = project(intrinsics, points, make_transform(R_prev_cur.T, np.zeros(3)))
    both = seen & still
    moved = Camera(intrinsics).rotated(before[both], R_prev_cur)
    assert both.sum() > 100
    assert np.abs(moved - after[both]).max() < 1e-3
    assert np.linalg.norm(after[both] - before[both], axis=1).min() > 5  # a real turn


def test_a_ray_turned_behind_the_camera_keeps_its_pixel():
    half_turn = so3_exp([0.0, np.pi, 0.0])
    np.testing.assert_array_equal(Camera(PINHOLE).rotated([[100.0, 50.0]], half_turn),
                                  [[100.0, 50.0]])


def test_a_camera_without_distortion_is_the_identity():
    plain = CameraIntrinsics(64, 48, 50.0, 50.0, 32.0, 24.0)
    camera = Camera(plain)
    assert camera.identity and lens_model(plain) == 'none'
    image = np.arange(64 * 48, dtype=np.uint8).reshape(48, 64)
    assert camera.remap(image) is image
    np.testing.assert_array_equal(camera.undistort([[3.0, 4.0]]), [[3.0, 4.0]])


def test_remapped_image_puts_a_point_where_the_pinhole_would():
    points = scene_points(40, seed=3)
    raw, inside = project(EUROC_CAM0, points)
    image = np.zeros((480, 752), np.uint8)
    for u, v in raw[inside]:
        cv2.circle(image, (round(u), round(v)), 2, 255, -1)
    rectified = Camera(EUROC_CAM0).remap(image)
    ideal = (points[:, :2] / points[:, 2:]) @ EUROC_CAM0.K[:2, :2].T + EUROC_CAM0.K[:2, 2]
    for u, v in ideal[inside]:
        if 5 < u < 747 and 5 < v < 475:
            assert rectified[round(v), round(u)] > 100


def test_a_stereo_pair_is_rectified_from_its_extrinsics():
    T_left_right = np.linalg.inv(T_BS0) @ T_BS1
    left, right, baseline = stereo_cameras(EUROC_CAM0, EUROC_CAM1, T_left_right)
    assert baseline == pytest.approx(np.linalg.norm(T_left_right[:3, 3]), rel=1e-6)
    points = scene_points(seed=1)
    raw_l, in_l = project(EUROC_CAM0, points)
    raw_r, in_r = project(EUROC_CAM1, points, np.linalg.inv(T_left_right))
    both = in_l & in_r
    pl, pr = left.undistort(raw_l[both]), right.undistort(raw_r[both])
    assert np.abs(pl[:, 1] - pr[:, 1]).max() < 0.01  # one row per match
    # depth from disparity, in the rectified left frame (rotated by R against the raw one)
    z_rect = (points[both] @ left.R.T)[:, 2]
    np.testing.assert_allclose(left.fx * baseline / (pl[:, 0] - pr[:, 0]), z_rect, rtol=1e-4)
    # without the extrinsics the pair is not a stereo pair
    assert stereo_cameras(EUROC_CAM0, EUROC_CAM1) is None


def test_rectified_camera_infos_are_used_as_given():
    T_left_right = np.linalg.inv(T_BS0) @ T_BS1
    left_info, right_info = rectify_stereo(EUROC_CAM0, EUROC_CAM1, T_left_right)
    assert right_info.baseline_m > 0.1  # what a stereo calibration writes into the right P
    left, _, baseline = stereo_cameras(left_info, right_info)
    assert baseline == pytest.approx(np.linalg.norm(T_left_right[:3, 3]), rel=1e-6)
    np.testing.assert_allclose(left.R, left_info.R)


def test_motion_in_rectified_coordinates_comes_back_in_the_raw_camera():
    R_rect_raw = so3_exp([0.02, -0.05, 0.01])
    camera = Camera(EUROC_CAM0, R=R_rect_raw)
    T_raw = make_transform(so3_exp([0.01, 0.2, -0.03]), [0.3, -0.1, 1.0])
    S = make_transform(R_rect_raw, np.zeros(3))
    T_rect = S @ T_raw @ np.linalg.inv(S)
    cov_rect = np.diag([1e-6, 2e-6, 3e-6, 1e-2, 2e-2, 3e-2])
    back = camera.to_raw(RelativePose(0, 1, T_rect, cov_rect))
    np.testing.assert_allclose(back.T_cprev_ccur, T_raw, atol=1e-12)
    J = np.kron(np.eye(2), R_rect_raw)
    np.testing.assert_allclose(J @ back.covariance_rot_trans @ J.T, cov_rect, atol=1e-15)
    assert not back.learned
    # a network's pose stays a network's (the smoother may model its scale)
    assert camera.to_raw(RelativePose(0, 1, T_rect, cov_rect, learned=True)).learned


@pytest.mark.parametrize('model, d, message', [
    ('kannala_weird', (0.1, 0, 0, 0), "'kannala_weird' is not supported"),
    ('plumb_bob', (0.1, 0.2, 0.0), 'takes 4, 5, 8, 12 or 14 coefficients, got 3'),
    ('equidistant', (0.1, 0.2, 0.0, 0.0, 0.0), r'takes 4 coefficients \(k1..k4\), got 5'),
])
def test_an_unusable_lens_is_named(model, d, message):
    bad = dataclasses.replace(EUROC_CAM0, distortion_model=model, distortion=d)
    with pytest.raises(DatasetError, match=message):
        lens_model(bad)


def test_an_unknown_model_without_coefficients_is_a_pinhole():
    assert lens_model(dataclasses.replace(EUROC_CAM0, distortion_model='unknown',
                                          distortion=(0.0,) * 5)) == 'none'
