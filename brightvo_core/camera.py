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
Camera models: raw pixels -> rectified pinhole pixels, for points and for whole images.

A camera's CameraInfo (or a dataset's calibration) gives K and the distortion D of the raw
image, and R, P of its rectified version - ROS image_proc's convention. Two lens models:
plumb_bob / radial-tangential / rational_polynomial (OpenCV's standard model, 4 to 14
coefficients) and equidistant (fisheye, k1..k4). The geometric front ends track on the raw
image and map the tracked points through ``Camera.undistort`` (cheap, and KLT keeps the sharp
raw pixels); the network gets remapped images (``Camera.remap``, maps built once per camera).

The rectified camera is rotated by R against the raw one, and the extrinsics (T_body_cam)
name the raw camera: ``Camera.to_raw`` turns a motion measured in rectified coordinates back.
A stereo pair whose CameraInfos describe no rectification (a right P without Tx) is rectified
here from the extrinsics between the two cameras (``stereo_cameras``), as a stereo calibration
does with cv2.stereoRectify.
"""

from brightvo_core.errors import DatasetError
from brightvo_core.types import CameraIntrinsics, RelativePose
import cv2
import numpy as np

STANDARD_MODELS = ('plumb_bob', 'rational_polynomial', 'radtan', 'radial-tangential',
                   'radial_tangential', 'pinhole')
FISHEYE_MODELS = ('equidistant', 'fisheye', 'kannala_brandt')
_STANDARD_SIZES = (4, 5, 8, 12, 14)
_UNDISTORT_CRITERIA = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 40, 1e-9)


def lens_model(intrinsics):
    """'none', 'standard' or 'fisheye'; an unknown model with non-zero coefficients raises."""
    if not intrinsics.distorted:
        return 'none'
    model = intrinsics.distortion_model.lower()
    n = len(intrinsics.distortion)
    where = f'camera {intrinsics.frame_id!r}'
    if model in STANDARD_MODELS:
        if n not in _STANDARD_SIZES:
            raise DatasetError(f'{where}: distortion model {model!r} takes 4, 5, 8, 12 or 14 '
                               f'coefficients, got {n}')
        return 'standard'
    if model in FISHEYE_MODELS:
        if n != 4:
            raise DatasetError(f'{where}: distortion model {model!r} takes 4 coefficients '
                               f'(k1..k4), got {n}')
        return 'fisheye'
    raise DatasetError(f'{where}: distortion model {model!r} is not supported (plumb_bob, '
                       'rational_polynomial, equidistant) and its coefficients are not zero')


class Camera:
    """One camera as the front ends use it: raw pixels in, rectified pinhole pixels out."""

    def __init__(self, intrinsics, R=None, P=None):
        self.raw = intrinsics
        self.model = lens_model(intrinsics)
        self.R = intrinsics.R if R is None else np.asarray(R, float)
        self.P = intrinsics.P if P is None else np.asarray(P, float)
        self.K = self.P[:3, :3].copy()
        self.fx = float(self.K[0, 0])
        self.identity = (self.model == 'none' and np.allclose(self.R, np.eye(3), atol=1e-9)
                         and np.allclose(self.K, intrinsics.K, atol=1e-9))
        self._maps = None

    @property
    def rectified(self):
        """Return the intrinsics of the rectified image (no distortion, R = I)."""
        k = self.K
        return CameraIntrinsics(self.raw.width, self.raw.height, k[0, 0], k[1, 1], k[0, 2],
                                k[1, 2], 'plumb_bob', (), self.raw.frame_id,
                                max(-self.P[0, 3] / self.P[0, 0], 0.0))

    def undistort(self, points):
        """(N, 2) raw pixel coordinates -> (N, 2) rectified pixel coordinates."""
        points = np.asarray(points, np.float64).reshape(-1, 2)
        if self.identity or len(points) == 0:
            return points.copy()
        return self._undistorted(points, self.R, self.K)

    def _undistorted(self, points, R=None, P=None):
        """(N, 2) raw pixels -> normalised rays of the raw camera, or pixels of (R, P)."""
        src = points.reshape(-1, 1, 2)
        D = np.array(self.raw.distortion)
        if self.model == 'fisheye':
            out = cv2.fisheye.undistortPoints(src, self.raw.K, D, R=R, P=P)
        else:
            # more iterations than OpenCV's default 5: EuRoC's k1 = -0.28 needs them at the
            # image corners
            out = cv2.undistortPoints(src, self.raw.K, D, R=R, P=P,
                                      criteria=_UNDISTORT_CRITERIA)
        return out.reshape(-1, 2)

    def rotated(self, points, R_prev_cur):
        """
        (N, 2) raw pixels -> where they appear after the raw camera turns by ``R_prev_cur``.

        Exact for points at infinity; near points move more, by their translation's parallax.
        A ray turned behind the camera keeps its pixel.
        """
        points = np.asarray(points, np.float64).reshape(-1, 2)
        if len(points) == 0:
            return points.copy()
        rays = np.column_stack([self._undistorted(points), np.ones(len(points))])
        turned = rays @ np.asarray(R_prev_cur, float)  # x_cur = R_prev_cur^T x_prev
        ahead = turned[:, 2] > 1e-6
        out = points.copy()
        if not ahead.any():
            return out
        K, D = self.raw.K, np.array(self.raw.distortion)
        obj = turned[ahead].reshape(-1, 1, 3)
        zero = np.zeros((3, 1))
        if self.model == 'fisheye':
            uv, _ = cv2.fisheye.projectPoints(obj, zero, zero, K, D)
        else:
            uv, _ = cv2.projectPoints(obj, zero, zero, K, D if self.model == 'standard' else None)
        out[ahead] = uv.reshape(-1, 2)
        return out

    def remap(self, image):
        """Return the rectified image (the maps are built at the first call)."""
        if self.identity:
            return image
        if self._maps is None:
            size = (self.raw.width, self.raw.height)
            D = np.array(self.raw.distortion)
            build = (cv2.fisheye.initUndistortRectifyMap if self.model == 'fisheye'
                     else cv2.initUndistortRectifyMap)
            self._maps = build(self.raw.K, D, self.R, self.K, size, cv2.CV_16SC2)
        return cv2.remap(image, *self._maps, cv2.INTER_LINEAR)

    def to_raw(self, relative):
        """Return a RelativePose measured in rectified coordinates in the raw camera's."""
        if relative is None or np.allclose(self.R, np.eye(3), atol=1e-12):
            return relative
        S = np.eye(4)
        S[:3, :3] = self.R  # x_rect = R x_raw
        J = np.kron(np.eye(2), self.R.T)  # [rot, trans] tangents turn with the frame
        return RelativePose(relative.t_prev_ns, relative.t_cur_ns,
                            np.linalg.inv(S) @ relative.T_cprev_ccur @ S,
                            J @ relative.covariance_rot_trans @ J.T, relative.metric,
                            relative.learned)


def points_from_disparity(K, baseline_m, points, right_x):
    """(N, 3) points in the rectified left camera of (N, 2) left pixels and their right x."""
    points = np.asarray(points, float).reshape(-1, 2)
    z = K[0, 0] * baseline_m / (points[:, 0] - np.asarray(right_x, float).reshape(-1))
    x = (points[:, 0] - K[0, 2]) / K[0, 0] * z
    y = (points[:, 1] - K[1, 2]) / K[1, 1] * z
    return np.stack([x, y, z], axis=1)


def stereo_cameras(left, right, T_left_right=None):
    """
    (left Camera, right Camera, baseline in m) of a stereo pair, or None when not rectifiable.

    CameraInfos that describe a rectification (the right P has Tx = -fx' B, as ROS stereo
    calibrations write) are used as given; otherwise the pair is rectified from T_left_right
    (the right camera's pose in the left camera's frame), or None comes back without it.
    """
    if right.baseline_m > 0:
        baseline = (left.P[0, 3] - right.P[0, 3]) / right.P[0, 0]
        return Camera(left), Camera(right), float(baseline)
    if T_left_right is None:
        return None
    left, right = rectify_stereo(left, right, T_left_right)
    return Camera(left), Camera(right), right.baseline_m


def rectify_stereo(left, right, T_left_right):
    """Both intrinsics with the rectification (R, P) of the pair filled in, as calibration does."""
    models = {lens_model(left), lens_model(right)} - {'none'}
    if len(models) > 1:
        raise DatasetError(f'cameras {left.frame_id!r} and {right.frame_id!r}: a fisheye and a '
                           'standard lens cannot be rectified as one pair')
    T_right_left = np.linalg.inv(np.asarray(T_left_right, float))
    R, t = T_right_left[:3, :3], T_right_left[:3, 3].reshape(3, 1)
    if np.linalg.norm(t) <= 0:
        raise DatasetError(f'cameras {left.frame_id!r} and {right.frame_id!r}: no baseline')
    size = (left.width, left.height)
    D1, D2 = np.array(left.distortion), np.array(right.distortion)
    if models == {'fisheye'}:
        R1, R2, P1, P2, _ = cv2.fisheye.stereoRectify(left.K, D1, right.K, D2, size, R, t,
                                                      cv2.fisheye.CALIB_ZERO_DISPARITY,
                                                      balance=0.0)
    else:
        # alpha 0: the rectified images hold valid pixels only (no black borders for the
        # network, no corners on an artificial edge)
        R1, R2, P1, P2, *_ = cv2.stereoRectify(left.K, D1 if len(D1) else None, right.K,
                                               D2 if len(D2) else None, size, R, t,
                                               flags=cv2.CALIB_ZERO_DISPARITY, alpha=0.0)
    return (_with_rectification(left, R1, P1), _with_rectification(right, R2, P2))


def _with_rectification(intrinsics, R, P):
    P = np.asarray(P, float)
    baseline = max(-P[0, 3] / P[0, 0], 0.0)
    return CameraIntrinsics(intrinsics.width, intrinsics.height, intrinsics.fx, intrinsics.fy,
                            intrinsics.cx, intrinsics.cy, intrinsics.distortion_model,
                            intrinsics.distortion, intrinsics.frame_id, baseline,
                            tuple(np.asarray(R, float).reshape(-1)), tuple(P.reshape(-1)))
