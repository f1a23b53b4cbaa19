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
Feature tracks over many frames: the measurements a sliding-window VIO keeps landmarks from.

Each corner gets an id when it is detected and keeps it while KLT follows it from frame to
frame, starting where the gyro's turn since the last frame puts it when the IMU is there. A
track ends when KLT loses it, when tracking it back does not return to where it started
(forward-backward check), or when it disagrees with the frame's epipolar geometry (MAGSAC on
the fundamental matrix of the undistorted points). When tracks thin out, new
corners are detected in the grid cells that have fewest, away from the live ones, so the
points stay spread over the image (a well-conditioned pose needs them spread). With a right
camera every live track is matched into the right image per frame (KLT along the rectified
row), which gives its depth at once. Points go out raw (tracking works on the sharp raw image)
and undistorted into the rectified pinhole camera (brightvo_core.camera), which is what the
back end's projection factors use.
"""

from dataclasses import dataclass, field

from brightvo_core.camera import Camera
from brightvo_core.errors import ConfigError
import cv2
import numpy as np

_LK_LEVELS = 3
_STEREO_WINDOW = (21, 11)  # rectified: a match lies on the same row
_MIN_RANSAC_POINTS = 15
_MIN_RANSAC_FLOW_PX = 1.0  # below this the epipolar geometry is undetermined: FB check only
_BLOCK = 7  # corner detection's window
_NOISE_KERNEL = np.array([[1, -2, 1], [-2, 4, -2], [1, -2, 1]], np.float32)
ENHANCEMENTS = ('normalised', 'clahe', 'global')
# ImageEnhancer('normalised'): the local statistics' scale, their coarse grid, the output's
# gain per local standard deviation and the floor under that deviation (grey levels)
_NORMALISE_SIGMA_PX = 8.0
_NORMALISE_STEP = 4
_NORMALISE_GAIN = 40.0
_NORMALISE_FLOOR = 2.0


@dataclass(frozen=True)
class TrackerConfig:
    """Tuning of the feature tracker (defaults for half to full KITTI size)."""

    max_features: int = 250
    grid_rows: int = 4
    grid_cols: int = 6
    min_distance_px: int = 12
    quality_level: float = 0.01
    # detect again when fewer than this fraction of max_features are alive
    redetect_fraction: float = 0.8
    forward_backward_px: float = 1.0
    ransac_threshold_px: float = 1.0
    stereo_max_row_error_px: float = 1.0
    stereo_min_disparity_px: float = 0.5
    # a corner's structure-tensor minimum eigenvalue over the image's noise variance must
    # reach this (0: off). Corners of pure sensor noise through the enhancer reach 0.0004-0.0013
    # (median 0.0006); by day real corners have a median of 0.008. Off by default: at 0.0015
    # the tracks last longer and stereo + IMU improved (60 s drives: day 0.36 -> 0.30 m, night
    # 0.88 -> 0.75 m), but it also drops weak real texture near the car, and one camera lost
    # scale after moving starts (the day bag cut 6 s in: 0.66 -> 6.5 m). Session 18, over the
    # 60 s drives of seeds 1-4, two cameras, ATE summed over the seeds in two runs each
    # (forward_backward_px 1.0 and 0.99): day 1.12 / 1.01 -> 0.97 / 0.91 m, night 3.45 / 3.27
    # -> 2.95 / 2.94 m; but at midnight no track is left, and hybrid stereo went 4.7 -> 19.7 m
    noise_floor: float = 0.0
    # start KLT where the gyro's turn since the last frame moves each track (``_guess``)
    gyro_guess: bool = True
    # KLT's window (px, square). A wider one lags behind looming texture: it takes in the
    # patch's surroundings, nearer or farther, that move otherwise than the corner. Against
    # the simulator's true geometry (`benchmarks/track_accuracy.py --frames 160:200`, seed 8's
    # day drive at 9.5 m/s, tracks 2-15 frames old) the median error along the ray from the
    # image centre was -0.95 px at 31, -0.41 px at 21 and -0.20 px at 15: the lag shrinks the
    # flow, and one camera read it as a slower car (0.72-0.77 of the speed while cruising).
    # (Another lag, ImageEnhancer's, is not the window's.) Session 22, 60 s drives, stereo +
    # IMU, 21 -> 15: ATE % median / worst over seeds 1-8 day 0.061 / 0.170 -> 0.054 /
    # 0.113, night 0.177 / 0.322 -> 0.170 / 0.302; dusk 0.081 / 0.151 -> 0.111 / 0.119 and
    # rain 0.108 / 0.172 -> 0.102 / 0.143 (seeds 1-4); real KITTI 01 head 1.95 -> 1.70 m,
    # EuRoC 3.8 -> 3.8 mm; one camera's tracks day 0.59 / 3.39 -> 0.46 / 2.06
    lk_window_px: int = 15
    # the contrast stretch the tracker works on (ImageEnhancer): 'clahe', 'global', 'normalised',
    # or None: 'global' with a right camera, 'clahe' with one. With two cameras CLAHE's drag
    # (ImageEnhancer) showed as a slow speed at night: the median ratio of estimated to true speed
    # above 3 m/s was 0.990-0.999 by night against 0.998-1.002 by day (seeds 1-8). On the global
    # one (session 25, 60 s drives, stereo + IMU, ATE % median / worst over seeds 1-8): night 0.170
    # / 0.302 -> 0.126 / 0.191, dusk 0.113 / 0.179 -> 0.068 / 0.138, rain 0.115 / 0.195 -> 0.097 /
    # 0.212, day 0.054 / 0.113 -> 0.060 / 0.120; real KITTI 01 head 1.596 -> 1.619 m, EuRoC 3.78 ->
    # 3.94 mm; hybrid at midnight (seeds 1-2) 4.25 / 0.95 -> 4.10 / 1.13 %. Only the freshest
    # tracks gain: against the true geometry the global one drags tracks one frame old less at
    # night, older ones no less, and by day it tracks worse (test_tracking.py). With one camera it
    # was worse: median over seeds 1-8 night 0.546 -> 0.941 % (7 of 8 seeds), day 0.458 -> 0.608;
    # CLAHE with 4x4 tiles or one tile, or corners found on CLAHE's image and tracked on the global
    # one, did not beat CLAHE with one camera either. 'normalised' (ImageEnhancer) tracks better at
    # night (seed 8, frames 160-199: tracks one frame old that kept less than half of their true
    # flow 13.5 -> 2.4 %, tracks 8-15 frames old radial -1.87 -> -1.02 px; by day no better), but
    # one camera's ATE did not follow. Session 27, 60 s drives, seeds 1-16, ATE % median / mean /
    # worst, CLAHE -> normalised: day 0.298 / 0.388 / 0.98 -> 0.309 / 0.426 / 1.68, dusk 0.371 /
    # 0.677 / 3.04 -> 0.273 / 0.497 / 2.08, night 0.410 / 0.672 / 3.02 -> 0.359 / 1.074 / 6.49,
    # rain 0.587 / 1.526 / 10.2 -> 0.420 / 1.552 / 11.4. Not a default: one camera's runaways come
    # from the drag that is left (README, session 27)
    enhancement: str | None = None


def default_enhancement(stereo):
    """
    Return the contrast stretch to track on: 'global' for a stereo rig, 'clahe' for one camera.

    TrackerConfig.enhancement says why; the classical front ends follow the same rule.
    """
    return 'global' if stereo else 'clahe'


def darkness(image, dark_level):
    """Return how much darker than ``dark_level`` the image's mean is (>= 1; noise grows)."""
    return max(1.0, dark_level / max(float(image.mean()), 1.0))


class ImageEnhancer:
    """
    Grey uint8 with its contrast stretched after a light blur: normalised, CLAHE or global.

    Low light: the stretch lifts the dark scene's texture so corners exist to track; the blur
    keeps it from amplifying sensor noise into corners.

    ``'clahe'`` maps each of its tiles by that tile's histogram, so the same grey becomes
    another value a few pixels on, and that mapping is fixed to the image, not to the scene: it
    pulls KLT's tracks towards standing still (session 22, `benchmarks/track_accuracy.py`, seed
    8 at 9.5 m/s, tracks one frame old, median error along the ray from the image centre: night
    -0.55 px on CLAHE's image against -0.22 px on the blurred grey, day -0.11 / -0.05). Where
    the flow is large (near the car at night, 25-60 px a frame) that pull holds half of the
    tracks near where they were: they keep less than half of their first frame's flow (session
    27), and the error lies along the epipolar line, where no check can see it.
    ``'global'``, a histogram equalisation, is one mapping for the whole image, and it lifts a
    dark image's contrast as well. ``'normalised'`` subtracts each pixel's local mean and
    divides by its local standard deviation (Gaussian, ``_NORMALISE_SIGMA_PX``): it moves
    with the scene as CLAHE's tiles do not, and it takes out light that changes slowly across
    the image (headlight beams, lamp pools), which a translating KLT window otherwise reads as
    motion. A FeatureTracker takes the one its ``TrackerConfig.enhancement`` says, the
    classical front ends ``default_enhancement``'s.
    """

    def __init__(self, kind='clahe'):
        if kind not in ENHANCEMENTS:
            raise ConfigError(f'image enhancement {kind!r}: one of {", ".join(ENHANCEMENTS)}')
        self.kind = kind
        self._clahe = cv2.createCLAHE(clipLimit=3.0, tileGridSize=(8, 8)) \
            if kind == 'clahe' else None

    def __call__(self, image):
        grey = image
        if grey.ndim == 3:
            grey = cv2.cvtColor(grey, cv2.COLOR_RGB2GRAY)
        if grey.dtype != np.uint8:
            grey = (grey >> 8).astype(np.uint8)
        blurred = cv2.GaussianBlur(grey, (3, 3), 0)
        if self.kind == 'global':
            return cv2.equalizeHist(blurred)
        if self.kind == 'clahe':
            return self._clahe.apply(blurred)
        return _normalised(blurred)


def _normalised(grey):
    """
    Return ``grey`` less its local mean, over its local standard deviation, as uint8 about 128.

    The local statistics vary slowly, so they are smoothed on a grid ``_NORMALISE_STEP`` times
    coarser and interpolated back (a third of the cost of full-size Gaussians). The floor keeps
    a flat patch's sensor noise from being stretched as far as texture.
    """
    image = grey.astype(np.float32)
    h, w = image.shape
    coarse = (max(1, w // _NORMALISE_STEP), max(1, h // _NORMALISE_STEP))

    def local_mean(values):
        small = cv2.resize(values, coarse, interpolation=cv2.INTER_AREA)
        small = cv2.GaussianBlur(small, (0, 0), _NORMALISE_SIGMA_PX / _NORMALISE_STEP)
        return cv2.resize(small, (w, h), interpolation=cv2.INTER_LINEAR)

    detail = image - local_mean(image)
    spread = np.sqrt(np.maximum(local_mean(detail * detail), 0.0)) + _NORMALISE_FLOOR
    return np.clip(128.0 + _NORMALISE_GAIN * detail / spread, 0, 255).astype(np.uint8)


@dataclass(frozen=True)
class TrackedFrame:
    """The live tracks of one frame; per-point arrays share one order."""

    t_ns: int
    ids: np.ndarray        # (N,) int64, unique per tracker
    raw: np.ndarray        # (N, 2) raw left pixels
    points: np.ndarray     # (N, 2) rectified left pixels (undistorted)
    right_x: np.ndarray    # (N,) rectified right pixel x of a stereo match, NaN without one
    ages: np.ndarray       # (N,) frames since the track began (0: detected in this frame)
    darkness: float = 1.0  # >= 1, how much darker than well lit (noise grows with it)
    counts: dict = field(default_factory=dict)

    @property
    def stereo(self):
        return np.isfinite(self.right_x)

    def __len__(self):
        return len(self.ids)


class FeatureTracker:
    """Tracks corners over a stream of frames; ``track`` per frame, in time order."""

    def __init__(self, camera, right_camera=None, config=None, dark_level=40.0):
        """``camera``, ``right_camera``: brightvo_core.camera.Camera (right: rectified pair)."""
        self.camera = camera if isinstance(camera, Camera) else Camera(camera)
        self.right_camera = right_camera
        self.config = config or TrackerConfig()
        self.dark_level = dark_level
        self.enhancement = self._enhancement()  # one of ENHANCEMENTS
        self._enhance = ImageEnhancer(self.enhancement)
        self._image = None     # enhanced previous left image
        self._raw = np.zeros((0, 2), np.float32)
        self._ids = np.zeros(0, np.int64)
        self._ages = np.zeros(0, np.int64)
        self._next_id = 0
        self.counters = {'detected': 0, 'lost': 0, 'forward-backward': 0, 'epipolar': 0,
                         'stereo matched': 0}

    def _enhancement(self):
        """Return the contrast stretch to track on: the config's, else by the camera count."""
        chosen = self.config.enhancement
        if chosen is None:
            return default_enhancement(self.right_camera is not None)
        if chosen not in ENHANCEMENTS:
            raise ConfigError(f'TrackerConfig.enhancement {chosen!r}: one of '
                              f'{", ".join(ENHANCEMENTS)} or None')
        return chosen

    def reset(self):
        """Forget the live tracks (the next frame starts new ones; ids keep increasing)."""
        self._image = None
        self._raw = np.zeros((0, 2), np.float32)
        self._ids = np.zeros(0, np.int64)
        self._ages = np.zeros(0, np.int64)

    def track(self, frame, R_prev_cur=None):
        """
        Follow the live tracks into ``frame`` (an ImageFrame), top up, match stereo.

        ``R_prev_cur``: the raw left camera's turn since the frame tracked last (the gyro's),
        or None; KLT then starts each track where that turn moves it (``_guess``).
        """
        image = self._enhance(frame.image)
        counts = {}
        if self._image is not None and len(self._ids):
            self._follow(self._image, image, counts, R_prev_cur)
        self._top_up(image, counts)
        self._image = image
        points = self.camera.undistort(self._raw)
        right_x = np.full(len(self._ids), np.nan)
        if self.right_camera is not None and frame.right is not None and len(self._ids):
            right_x = self._match_right(image, self._enhance(frame.right), points)
        counts['stereo'] = int(np.isfinite(right_x).sum())
        self.counters['stereo matched'] += counts['stereo']
        return TrackedFrame(frame.t_ns, self._ids.copy(), self._raw.astype(np.float64),
                            points, right_x, self._ages.copy(),
                            darkness(frame.image, self.dark_level), counts)

    def _follow(self, previous, image, counts, R_prev_cur):
        p0 = self._raw.reshape(-1, 1, 2)
        p1, ok1, _ = self._klt(previous, image, p0, self._guess(p0, R_prev_cur))
        back, ok2, _ = self._klt(image, previous, p1, self._guess(
            p1, None if R_prev_cur is None else R_prev_cur.T))
        p1 = p1.reshape(-1, 2)
        h, w = image.shape[:2]
        inside = ((p1[:, 0] >= 0) & (p1[:, 0] <= w - 1) & (p1[:, 1] >= 0)
                  & (p1[:, 1] <= h - 1))
        found = (ok1[:, 0] == 1) & (ok2[:, 0] == 1) & inside
        consistent = np.linalg.norm(back.reshape(-1, 2) - self._raw, axis=1) \
            < self.config.forward_backward_px
        good = found & consistent
        counts['lost'] = int((~found).sum())
        counts['forward-backward'] = int((found & ~consistent).sum())
        good &= self._epipolar_inliers(self._raw, p1, good, counts)
        self.counters['lost'] += counts['lost']
        self.counters['forward-backward'] += counts['forward-backward']
        self._raw = p1[good].astype(np.float32)
        self._ids = self._ids[good]
        self._ages = self._ages[good] + 1
        counts['tracked'] = int(good.sum())

    def _guess(self, points, R_prev_cur):
        """
        Return KLT's initial positions: where the camera's turn moves ``points`` (or None).

        A turn moves every track at once, by up to tens of pixels; started from the old
        position, KLT settles on the wrong period of a repeating texture (a facade's windows)
        consistently enough to pass both checks. Sim day bag, 8-11 s: of the tracks that pass
        forward-backward, 29 % land > 2 px from the true geometry's position, 9 % when KLT
        starts from the true turn (and 9 % from the true turn and depth: translation adds
        little between frames).
        """
        if R_prev_cur is None or not self.config.gyro_guess:
            return None
        return self.camera.rotated(points.reshape(-1, 2), R_prev_cur).astype(
            np.float32).reshape(-1, 1, 2)

    def _klt(self, image_a, image_b, points, guess):
        flags = 0 if guess is None else cv2.OPTFLOW_USE_INITIAL_FLOW
        window = (self.config.lk_window_px,) * 2
        return cv2.calcOpticalFlowPyrLK(image_a, image_b, points, guess, winSize=window,
                                        maxLevel=_LK_LEVELS, flags=flags)

    def _epipolar_inliers(self, p0, p1, good, counts):
        """Mask of the tracks that fit the frame's fundamental matrix (all when undetermined)."""
        keep = np.ones(len(p0), bool)
        index = np.flatnonzero(good)
        counts['epipolar'] = 0
        if len(index) < _MIN_RANSAC_POINTS:
            return keep
        u0 = self.camera.undistort(p0[index])
        u1 = self.camera.undistort(p1[index])
        if np.median(np.linalg.norm(u1 - u0, axis=1)) < _MIN_RANSAC_FLOW_PX:
            return keep
        try:
            F, mask = cv2.findFundamentalMat(u0, u1, cv2.USAC_MAGSAC,
                                             self.config.ransac_threshold_px, 0.999)
        except cv2.error:  # MAGSAC asserts on some degenerate sets (a dark frame of sim_night)
            F = mask = None
        if F is None or mask is None:
            return keep
        outliers = index[mask.ravel() == 0]
        keep[outliers] = False
        counts['epipolar'] = len(outliers)
        self.counters['epipolar'] += len(outliers)
        return keep

    def _top_up(self, image, counts):
        """Detect corners in the emptiest grid cells when the live tracks got few."""
        c = self.config
        need = c.max_features - len(self._ids)
        counts['new'] = 0
        if need < (1.0 - c.redetect_fraction) * c.max_features and len(self._ids):
            return
        mask = np.full(image.shape[:2], 255, np.uint8)
        for x, y in np.rint(self._raw).astype(int).tolist():
            cv2.circle(mask, (x, y), c.min_distance_px, 0, -1)
        corners = cv2.goodFeaturesToTrack(image, 3 * need, self._quality_level(image),
                                          c.min_distance_px, mask=mask, blockSize=_BLOCK)
        if corners is None:
            return
        chosen = self._spread(corners.reshape(-1, 2), image.shape[:2], need)
        n = len(chosen)
        self._raw = np.concatenate([self._raw, chosen.astype(np.float32)])
        self._ids = np.concatenate([self._ids, np.arange(self._next_id, self._next_id + n)])
        self._ages = np.concatenate([self._ages, np.zeros(n, np.int64)])
        self._next_id += n
        counts['new'] = n
        self.counters['detected'] += n

    def _quality_level(self, image):
        """
        Return goodFeaturesToTrack's relative quality level, raised above the image's noise.

        Its quality is relative to the strongest corner, so in a frame of sensor noise (no
        light: only the headlights' patch) it picks noise; the floor is absolute, in units of
        the noise variance (Immerkaer's estimate: a Laplacian-difference kernel).
        """
        c = self.config
        if c.noise_floor <= 0:
            return c.quality_level
        eigen = cv2.cornerMinEigenVal(image, _BLOCK, 3)
        sigma = np.sqrt(np.pi / 2) / 6 * np.mean(np.abs(
            cv2.filter2D(image.astype(np.float32), -1, _NOISE_KERNEL)[1:-1, 1:-1]))
        strongest = float(eigen.max())
        if strongest <= 0:
            return c.quality_level
        return float(np.clip(c.noise_floor * sigma ** 2 / strongest, c.quality_level, 1.0))

    def _spread(self, corners, shape, need):
        """Up to ``need`` corners (strongest first), filling the cells with fewest tracks first."""
        c = self.config
        h, w = shape
        cells = c.grid_rows * c.grid_cols

        def cell(points):
            row = np.clip((points[:, 1] * c.grid_rows / h).astype(int), 0, c.grid_rows - 1)
            col = np.clip((points[:, 0] * c.grid_cols / w).astype(int), 0, c.grid_cols - 1)
            return row * c.grid_cols + col

        occupancy = np.bincount(cell(self._raw), minlength=cells) if len(self._raw) else \
            np.zeros(cells, int)
        quota = -(-c.max_features // cells)  # ceil
        chosen = []
        for i, k in enumerate(cell(corners)):  # goodFeaturesToTrack sorts by strength
            if occupancy[k] < quota:
                occupancy[k] += 1
                chosen.append(i)
                if len(chosen) == need:
                    break
        return corners[chosen]

    def _match_right(self, left, right, points):
        """Rectified right x per track (NaN where KLT finds no match on the same row)."""
        c = self.config
        pts = self._raw.reshape(-1, 1, 2)
        guess = pts.copy()
        guess[:, 0, 0] -= 5.0  # a nudge towards the right image's smaller x
        p_right, ok, _ = cv2.calcOpticalFlowPyrLK(left, right, pts, guess,
                                                  winSize=_STEREO_WINDOW, maxLevel=_LK_LEVELS,
                                                  flags=cv2.OPTFLOW_USE_INITIAL_FLOW)
        rect = self.right_camera.undistort(p_right.reshape(-1, 2))
        disparity = points[:, 0] - rect[:, 0]
        good = ((ok[:, 0] == 1) & (np.abs(rect[:, 1] - points[:, 1]) < c.stereo_max_row_error_px)
                & (disparity > c.stereo_min_disparity_px))
        return np.where(good, rect[:, 0], np.nan)
