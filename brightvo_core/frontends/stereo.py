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
Stereo classical front end: metric motion from a stereo pair and the next left image.

Corners of the previous left image are matched into its right image by KLT on the raw
images; mapped into the rectified pair (brightvo_core.camera: the CameraInfos' R and P, or a
rectification from the cameras' extrinsics), a match lies on one row and its disparity gives
depth Z = f B / d. The same corners are tracked into the current left image, and PnP with
RANSAC on (3-D point, undistorted 2-D track) gives the metric camera motion. Like the
monocular front end it enhances contrast (a global histogram equalisation here, CLAHE
there), checks inlier counts and inflates its covariance as the image gets dark or inliers
few.
"""

from brightvo_core.camera import points_from_disparity, stereo_cameras
from brightvo_core.errors import DatasetError
from brightvo_core.frontends.geometric import GeometricConfig, GeometricFrontend
from brightvo_core.geometry import invert_transform, make_transform
from brightvo_core.types import RelativePose
import cv2
import numpy as np

_MIN_DISPARITY_PX = 0.5
_MAX_ROW_ERROR_PX = 1.0


class StereoFrontend(GeometricFrontend):
    """RelativePoseEstimator on frames that carry their right image (ImageFrame.right)."""

    name = 'stereo'
    metric = True
    stereo = True

    def __init__(self, left, right, T_left_right=None, config=None, translation_sigma_m=0.01,
                 translation_fraction=0.01):
        """``left``, ``right``: CameraIntrinsics; T_left_right when their R, P do not rectify."""
        cameras = stereo_cameras(left, right, T_left_right)
        if cameras is None or not cameras[2] > 0:
            raise DatasetError(f'cameras {left.frame_id!r} and {right.frame_id!r}: no stereo '
                               'baseline (no Tx in the right P and no extrinsics between them)')
        # PnP on metric points pins the rotation far better than the essential matrix: on
        # simulated day and night drives the errors were 0.3-0.6 mrad per frame pair
        super().__init__(left, config or GeometricConfig(rotation_sigma_rad=0.001),
                         camera=cameras[0])
        self.right_camera = cameras[1]
        self.baseline_m = cameras[2]
        self.translation_sigma_m = translation_sigma_m
        self.translation_fraction = translation_fraction
        self.counters.update({'no right image': 0, 'pnp failed': 0})

    def estimate(self, previous, current):
        if previous.right is None:
            self.counters['no right image'] += 1
            return None
        prev_left = self._enhanced(previous)
        prev_right = self._enhance(previous.right)
        cur_left = self._enhanced(current)
        self._cache = (current.t_ns, cur_left)
        tracks = self._track(prev_left, cur_left)
        if tracks is None:
            return None
        p0, p1 = tracks
        points, keep = self._triangulate(prev_left, prev_right, p0)
        if keep.sum() < self.config.min_inliers:
            self.counters['too few inliers'] += 1
            return None
        p1 = self.camera.undistort(p1[keep])
        return self.camera.to_raw(self.motion_from_points(previous, current, points, p1,
                                                          self.darkness(previous)))

    def points_from_disparity(self, points, right_x):
        """Return 3-D points (rectified left camera) of rectified left pixels and right x."""
        return points_from_disparity(self.K, self.baseline_m, points, right_x)

    def _triangulate(self, left, right, p0):
        """3-D points (previous rectified left camera frame) of the corners that match across."""
        pts = p0.reshape(-1, 1, 2).astype(np.float32)
        guess = pts.copy()
        guess[:, 0, 0] -= 5.0  # a nudge towards the right image's smaller x
        p_right, ok, _ = cv2.calcOpticalFlowPyrLK(left, right, pts, guess, winSize=(21, 11),
                                                  maxLevel=3,
                                                  flags=cv2.OPTFLOW_USE_INITIAL_FLOW)
        p0 = self.camera.undistort(p0)
        p_right = self.right_camera.undistort(p_right[:, 0])
        disparity = p0[:, 0] - p_right[:, 0]
        keep = ((ok[:, 0] == 1) & (np.abs(p_right[:, 1] - p0[:, 1]) < _MAX_ROW_ERROR_PX)
                & (disparity > _MIN_DISPARITY_PX))
        return self.points_from_disparity(p0[keep], p_right[keep, 0]), keep

    def motion_from_points(self, previous, current, points, p1, darkness):
        """Return the RelativePose (rectified camera) by PnP of 3-D points seen at p1, or None."""
        if len(points) < self.config.min_inliers:
            self.counters['too few inliers'] += 1
            return None
        ok, rvec, tvec, inliers = cv2.solvePnPRansac(
            points, p1, self.K, None, iterationsCount=200,
            reprojectionError=2.0 * self.config.ransac_threshold_px, confidence=0.999,
            flags=cv2.SOLVEPNP_ITERATIVE)
        if not ok or inliers is None or len(inliers) < self.config.min_inliers:
            self.counters['pnp failed'] += 1
            return None
        R, _ = cv2.Rodrigues(rvec)
        T = invert_transform(make_transform(R, tvec.reshape(3)))  # PnP gives T_ccur_cprev
        n = len(inliers)
        step = np.linalg.norm(T[:3, 3])
        sigma_t = np.hypot(self.translation_sigma_m,
                           self.translation_fraction * step) * self._inflation(n, darkness)
        return RelativePose(previous.t_ns, current.t_ns, T,
                            self._covariance(n, darkness, sigma_t), metric=True)


class StereoPairing:
    """
    Joins left and right images of the same stamp into one frame, in time order.

    A left image goes on when its right partner arrives, or alone when a newer left image
    shows the partner is not coming; without stereo, left images go on at once.
    """

    def __init__(self, stereo):
        self.stereo = stereo
        self._left = {}
        self._right = {}
        self.unpaired = 0  # left images that went on alone (their right one came late or not)

    def add(self, frame, is_right):
        if not self.stereo:
            return [frame]
        (self._right if is_right else self._left)[frame.t_ns] = frame
        ready = []
        for t in sorted(self._left):
            if t in self._right:
                ready.append(self._left.pop(t).with_right(self._right.pop(t).image))
            elif not is_right and t < frame.t_ns:
                ready.append(self._left.pop(t))  # its partner never came
                self.unpaired += 1
        for t in [t for t in self._right if t < frame.t_ns - 1_000_000_000]:
            del self._right[t]  # an orphan right image
        return ready
