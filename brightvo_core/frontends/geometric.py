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
The classical front end: KLT feature tracks, essential matrix with RANSAC, recoverPose.

Low light: CLAHE before detection, a minimum-inlier check, and a covariance that grows as
inliers get few and the image gets dark, so the smoother leans on the IMU exactly when vision
is weak. Without parallax (standing still, pure rotation) the essential matrix is meaningless
(and recoverPose can return a flipped pose): the rotation then comes from the homography and
the translation is reported as zero with a variance bounded by the tiny flow.
Monocular, so the translation is a direction (RelativePose.metric False). Points are tracked
on the raw image and undistorted (brightvo_core.camera) before any geometry.
"""

from dataclasses import dataclass
import logging

from brightvo_core.camera import Camera
from brightvo_core.geometry import invert_transform, make_transform, so3_exp, so3_log
from brightvo_core.tracking import darkness, default_enhancement, ImageEnhancer
from brightvo_core.types import RelativePose
import cv2
import numpy as np

LOG = logging.getLogger(__name__)
_UNOBSERVED_TRANSLATION_M = 100.0
_STATIC_FLOW_PX = 0.3  # a 0.05 deg turn moves a 720 px focal length image by ~0.6 px
_STATIC_DEPTH_M = 10.0


@dataclass(frozen=True)
class GeometricConfig:
    """Tuning of the classical front end (defaults for KITTI-like 10 Hz driving)."""

    max_features: int = 800
    min_distance_px: int = 8
    min_inliers: int = 25
    ransac_threshold_px: float = 1.0
    forward_backward_px: float = 1.0
    min_parallax_px: float = 1.0
    # measured on simulated day pairs with MAGSAC (half / full KITTI size): rotation errors
    # up to 0.4 / 0.2 mrad, direction errors up to 12 / 7 mrad; about twice that as sigmas
    rotation_sigma_rad: float = 0.001
    direction_sigma_rad: float = 0.015
    sigma_inliers: int = 200  # below this many inliers the sigmas grow as 1/sqrt(inliers)
    dark_level: float = 40.0  # mean grey level below which uncertainty is inflated


class GeometricFrontend:
    """RelativePoseEstimator on grey frames with known intrinsics."""

    name = 'geometric'
    metric = False
    stereo = False

    def __init__(self, intrinsics, config=None, camera=None):
        self.camera = camera or Camera(intrinsics)
        self.K = self.camera.K
        self.fx = self.camera.fx
        self.config = config or GeometricConfig()
        # a stereo rig's on one global mapping, as the feature tracker's: CLAHE's tiles drag
        # KLT. Session 25, StereoFrontend + IMU, 60 s drives, seeds 1-8, ATE % median / worst:
        # night 0.539 / 0.651 -> 0.430 / 0.640, dusk 0.375 / 0.497 -> 0.311 / 0.386, day 0.116
        # / 0.257 -> 0.132 / 0.193
        self._enhance = ImageEnhancer(default_enhancement(self.stereo))
        self._cache = None  # (t_ns, enhanced image) of the last current frame
        self.counters = {'no features': 0, 'too few inliers': 0, 'no parallax': 0,
                         'degenerate': 0}

    def _enhanced(self, frame):
        if self._cache is not None and self._cache[0] == frame.t_ns:
            return self._cache[1]
        return self._enhance(frame.image)

    def estimate(self, previous, current):
        prev_img, cur_img = self._enhanced(previous), self._enhanced(current)
        self._cache = (current.t_ns, cur_img)
        tracks = self._track(prev_img, cur_img)
        if tracks is None:
            return None
        p0, p1 = (self.camera.undistort(p) for p in tracks)
        return self.camera.to_raw(self.motion_from_matches(previous, current, p0, p1,
                                                           self.darkness(previous)))

    def darkness(self, frame):
        """Return how much darker than ``dark_level`` the frame is (>= 1; noise grows with it)."""
        return darkness(frame.image, self.config.dark_level)

    def motion_from_matches(self, previous, current, p0, p1, darkness):
        """Return the RelativePose (rectified camera) of matched rectified pixels, or None."""
        if len(p0) < self.config.min_inliers:
            self.counters['too few inliers'] += 1
            return None
        flow = np.median(np.linalg.norm(p1 - p0, axis=1))
        if flow < self.config.min_parallax_px:
            self.counters['no parallax'] += 1
            return self._rotation_only(previous, current, p0, p1, flow, darkness)
        return self._essential(previous, current, p0, p1, darkness)

    def _track(self, prev_img, cur_img):
        c = self.config
        p0 = cv2.goodFeaturesToTrack(prev_img, c.max_features, 0.01, c.min_distance_px,
                                     blockSize=7)
        if p0 is None or len(p0) < c.min_inliers:
            self.counters['no features'] += 1
            return None
        p1, ok1, _ = cv2.calcOpticalFlowPyrLK(prev_img, cur_img, p0, None, winSize=(21, 21),
                                              maxLevel=3)
        back, ok2, _ = cv2.calcOpticalFlowPyrLK(cur_img, prev_img, p1, None, winSize=(21, 21),
                                                maxLevel=3)
        good = ((ok1[:, 0] == 1) & (ok2[:, 0] == 1)
                & (np.linalg.norm(back - p0, axis=2)[:, 0] < c.forward_backward_px))
        if good.sum() < c.min_inliers:
            self.counters['too few inliers'] += 1
            return None
        return p0[good, 0].astype(np.float64), p1[good, 0].astype(np.float64)

    def _inflation(self, inliers, darkness):
        return darkness * np.sqrt(max(1.0, self.config.sigma_inliers / max(inliers, 1)))

    def _covariance(self, inliers, darkness, translation_sigma):
        rot = self.config.rotation_sigma_rad * self._inflation(inliers, darkness)
        return np.diag([rot ** 2] * 3 + [translation_sigma ** 2] * 3)

    def _essential(self, previous, current, p0, p1, darkness):
        c = self.config
        # MAGSAC++ rather than plain RANSAC: measured 7-10x smaller rotation and direction
        # errors on the same pairs (0.01 vs 0.08 deg, 0.2 vs 2.3 deg median at half size)
        E, mask = cv2.findEssentialMat(p0, p1, self.K, cv2.USAC_MAGSAC, 0.999,
                                       c.ransac_threshold_px)
        if E is None or E.shape != (3, 3) or mask.sum() < c.min_inliers:
            self.counters['too few inliers'] += 1
            return None
        inliers = int(mask.sum())
        # distanceThresh: count far points too (the default 50 baselines rejects most of a
        # street scene at walking pace and makes every pair look degenerate)
        good, R, t, _, _ = cv2.recoverPose(E, p0, p1, self.K, distanceThresh=1e4,
                                           mask=mask.copy())
        if good < 0.5 * inliers:  # most points behind a camera: a flipped, wrong solution
            self.counters['degenerate'] += 1
            return None
        # recoverPose gives x_cur = R x_prev + t, i.e. T_ccur_cprev
        T = invert_transform(make_transform(R, t.reshape(3)))
        T[:3, 3] /= max(np.linalg.norm(T[:3, 3]), 1e-12)
        direction_sigma = c.direction_sigma_rad * self._inflation(good, darkness)
        return RelativePose(previous.t_ns, current.t_ns, T,
                            self._covariance(good, darkness, direction_sigma), metric=False)

    def _rotation_only(self, previous, current, p0, p1, flow, darkness):
        """Too little parallax: rotation from the homography, translation zero."""
        if flow < _STATIC_FLOW_PX:
            # the image did not move: no rotation either (a homography fitted to sub-pixel
            # noise would invent a few mrad), and no more translation than the flow allows
            # for scene points at street distances
            sigma_t = max(0.005, flow / self.fx * _STATIC_DEPTH_M)
            cov = self._covariance(len(p0), darkness, sigma_t)
            return RelativePose(previous.t_ns, current.t_ns, np.eye(4), cov, metric=True)
        H, mask = cv2.findHomography(p0, p1, cv2.RANSAC, 2.0)
        if H is None:
            return None
        K_inv = np.linalg.inv(self.K)
        M = K_inv @ H @ self.K
        U, _, Vt = np.linalg.svd(M)
        R_cur_prev = U @ np.diag([1, 1, np.linalg.det(U @ Vt)]) @ Vt
        R = R_cur_prev.T
        R = so3_exp(so3_log(R))  # re-orthonormalise
        # the flow cannot tell a slow roll from standing: the translation is not observed
        # (zero with a wide spread); the IMU and the still detector decide
        cov = self._covariance(int(mask.sum()), darkness, _UNOBSERVED_TRANSLATION_M)
        return RelativePose(previous.t_ns, current.t_ns, make_transform(R, np.zeros(3)), cov,
                            metric=True)
