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
Landmarks in the window: feature tracks as 3-D points L(n) observed from keyframes X(k).

Each observation is a projection factor on (X(k), L(n)): a stereo factor (left u, right u, v)
where the track has a stereo match in that frame, a monocular one otherwise, with a robust
kernel: with one camera Huber's, so a bad match pulls with bounded force; with a stereo rig
Tukey's in a lit frame once the window has settled, so a match far off does not pull at all
(``LandmarkConfig.stereo_tukey_c``, ``tukey_after_keyframes``). The kernels' sigma is the
camera's own, calibrated online from the window's reprojection residuals (a robust scale:
a real camera's matches are worse than the simulator's). A landmark starts at its
first stereo depth, or, with one camera, once two of its observations see it under enough
parallax (triangulated from the keyframe poses of then); a weak prior (metres) keeps a point
that is left with one monocular observation from being undetermined without adding
information worth the name.

Why explicit points and not GTSAM's smart factors: the Python wrapper's only smart factor for
a stereo rig linearises to a rank-deficient Hessian that the smoother's QR elimination cannot
take, and with Cholesky the window's conditioning (IMU 1e11 against a gauge of 1) failed
after a few dozen keyframes; projection factors are Jacobians and keep QR.

Marginalisation. A point from a stereo depth is observed while its first observation is in
the window (``window_s``, shorter than the smoother's lag). Then it retires: its observations
are replaced by the same ones less certain (``fold_sigma_scale``), it takes no new ones, and
a track that goes on starts a new point, L(n + 1). The retired point carries its first
keyframe's stamp, so the smoother marginalises it with that keyframe, its weak prior removed
in that update. So its observations enter the smoother's prior once, as a factor on the few
keyframes that saw it; the prior never couples points with each other, and holds no position
fix made of thousands of weak point priors. (Points marginalised before their keyframes made
GTSAM's fixed-lag smoother raise from its variable index.) At face value, linearised once and
for all, the folded observations cost accuracy and made the position covariance
overconfident.

Before (session 10), every point dropped the observations of aging keyframes and lived on,
and the prior kept only the IMU between the past and the window. Over 60 s stereo + IMU
drives (day / dusk / night), fresh stereo points with their information folded in took the
odometry ATE from 0.36 / 0.60 / 0.88 m to 0.27 / 0.43 / 0.75 m and the yaw NEES from 0.23 /
0.16 / 0.03 to 0.31 / 0.30 / 0.29 (1 is consistent; still too cautious), position NEES 3.9 /
3.8 / 3.3 -> 3.9 / 5.3 / 5.3.

A monocular point drops its old observations and lives on with the rest, unless it is seen
under a wide angle: then its old observations are folded in like a stereo point's and leave
with their keyframes, while the point goes on (``leaving``, ``mono_fold_parallax_rad``).
Marginalised at any angle, a depth from a degree or two of parallax locked into the prior;
dropped at every angle, nothing one camera saw ever reached the prior, which then held the
IMU alone, and the scale rested on the last second of tracks.
"""

from dataclasses import dataclass

from brightvo_core.camera import points_from_disparity
import gtsam
from gtsam.symbol_shorthand import L, X
import numpy as np

# residuals (per axis) before the calibrated sigma replaces the nominal one: a few keyframes'
_CALIBRATION_WARMUP = 500


@dataclass(frozen=True)
class LandmarkConfig:
    """Noise, gating, initialisation and window of the landmarks."""

    # per observation, at full light (scaled by the frame's darkness): where the calibration
    # starts (and stays, with calibration_residuals 0). On the 60 s drives (stereo + IMU,
    # seeds 1-4) 1 px fixed gave the ATE of 0.25 px (day 0.069 against 0.067 %, night 0.155
    # against 0.179 %), but a position NEES of 0.6-3.1: the sigma sets the covariance more
    # than the estimate
    pixel_sigma_px: float = 0.25
    huber_k: float = 1.345        # in sigmas: the usual 95 %-efficiency Huber threshold
    # a stereo rig's observations take Tukey's biweight instead, which gives a match beyond
    # this many (calibrated) sigmas no weight at all (Huber's keeps pulling with bounded
    # force); 0: Huber. Redescending is safe there because a stereo point starts at its depth,
    # close to where it is; one camera's starts from a degree of parallax and would lose the
    # observations that place it (Tukey 4 took a day drive of seed 3 from 0.52 to 31 m).
    # Session 21, 60 s drives, stereo + IMU, ATE % of the path, median / worst over seeds 1-4,
    # sigma calibrated, Tukey 5 -> 4: day 0.058 / 0.075 -> 0.053 / 0.065 (seeds 5-8 0.070 /
    # 0.189 -> 0.062 / 0.181), night 0.178 / 0.226 -> 0.164 / 0.234 (0.246 / 0.317 -> 0.227 /
    # 0.323), dusk 0.092 / 0.174 -> 0.083 / 0.151, rain 0.126 / 0.181 -> 0.105 / 0.190. With
    # the nominal sigma fixed, Tukey 4 was no better than 5 (day 0.068, night 0.182) and, from
    # the first keyframe, took the real EuRoC snippet from 4.0 to 7.3 mm: 4 x 0.25 px cut
    # into a real camera's matches. A frame darker than the front end's dark level (its sigma
    # inflated: headlights only) keeps Huber: most of its corners are sensor noise, and Tukey
    # took hybrid stereo at midnight from 4.69 / 3.76 to 9.43 / 5.11 m (seeds 1, 2)
    stereo_tukey_c: float = 4.0
    # Huber still for this many keyframes after the window starts: the states are unsure
    # then, and a prediction more than 5 sigmas off is their error, not the match's. Starts
    # while driving (`benchmarks/moving_start.py`, stereo, cut 9 s day / 6 s night): Huber
    # 0.31 / 0.36 m, Tukey from the start 0.97 / 0.90 m, after 15 keyframes 0.27 / 0.27 m;
    # 60 s drives night 0.178 (0.224), day 0.067 (0.055), dusk 0.104, rain 0.110 %; KITTI 01
    # head 1.97 m, EuRoC 4.0 mm
    tukey_after_keyframes: int = 15
    gate_px: float = 8.0          # a prediction this far off ends the track's use
    max_distance_m: float = 120.0
    min_disparity_px: float = 1.0
    min_parallax_rad: float = 0.02   # monocular triangulation: rays this far apart (~1 deg)
    prior_sigma_m: float = 10.0      # plus the point's distance: weak on purpose
    # observations are kept this long (the states for the smoother's lag): on the day drive
    # 1 s gave 0.21 m ATE at a third of 2 s's cost (0.29 m), 0.6 s 0.21 m
    window_s: float = 1.0
    # new points only while a keyframe sees fewer than this many: the smoother's cost grows
    # faster than their number. Day / night / KITTI 01 ATE: 60 points 0.17 / 0.64 / 2.2 m,
    # 100 0.21 / 0.50 / 2.05 m at twice the time
    max_points: int = 60
    # with fewer observations than this in a keyframe, the front end's pairwise pose is the
    # visual measurement of that keyframe instead
    min_observations: int = 12
    # a stereo depth starts a point only on a track followed this many frames (a younger one
    # waits like a single camera's, for parallax). Corners of sensor noise (a frame lit only by
    # headlights) pass forward-backward and RANSAC by chance now and then (35 of 250 a frame
    # at midnight) but seldom twice, and their stereo depths are random. Hybrid stereo + IMU
    # at midnight: 348 m ATE with 0, 94 m with 1, 19.5 m with 2
    min_track_age: int = 2
    # a frame darker than this (tracking.darkness: the front end's dark level over the mean
    # grey; 1: lit) observes no landmarks and starts none. Off (inf) where the tracks are the
    # only visual measurement; the hybrid front end sets 1 (frontends.hybrid says why)
    max_darkness: float = float('inf')
    # the sigma of a retiring stereo point's observations as they are folded into the prior,
    # times the root of their number (``LandmarkWindow._folded``). 60 s drives, stereo + IMU,
    # odometry ATE day / dusk / night and position | yaw NEES, measured with points that were
    # marginalised as they retired: 1: 0.39 / 0.56 / 0.71 m, 4.4 / 19 / 22 | 1.4 / 0.9 /
    # 0.7; 2: 0.28 / 0.48 / 0.70 m, 3.2 / 10 / 8.9 | 0.6 / 0.6 / 0.4; 4: 0.21 / 0.43 /
    # 0.72 m, 3.7 / 5.5 / 5.6 | 0.2 / 0.2 / 0.3; 1000: 0.20 / 0.39 / 0.68 m, 3.0 / 3.3 / 2.8 |
    # 0.1 / 0.1 / 0.04. 4 is the least inflation whose position NEES stays below 9
    fold_sigma_scale: float = 4.0
    # a monocular point whose rays, from its oldest leaving observation and from its newest,
    # meet at this angle or more folds its leaving observations into the prior (as a stereo
    # point's, ``fold_sigma_scale``) and lives on; below it they are dropped (0: fold every
    # one's; a large value: drop every one's, as before session 26).
    # Dropped, they left the prior the IMU alone: one camera's scale held for the second of
    # tracks in the window, and while the car cruised it wandered with the accelerometer
    # bias and the tilt (speed 0.89-1.54 of the truth in 5 s, day seed 2). Session 26, 60 s
    # drives, one camera + IMU, ATE % median / mean / worst over seeds 1-8, all dropped ->
    # 0.05 / 0.1 rad: day 0.458 / 0.733 / 2.09 -> 0.228 / 0.307 / 0.691 / 0.261 / 0.332 /
    # 0.862, night 0.546 / 0.811 / 2.19 -> 0.227 / 0.454 / 1.30 / 0.167 / 0.379 / 1.58;
    # position NEES day 3.3 -> 7.1 / 4.8, night 3.2 -> 6.0 / 5.7; held-out day seeds 9-16 at
    # 0.1: 1.05 / 1.18 / 2.18 -> 0.37 / 0.44 / 0.98. Every point retired as a stereo one
    # was far worse (session 25: day 3.1, night 6.1 % median, NEES in the hundreds), and
    # every one folded (0, session 17) broke a start from rest (README). The risk is a bias the
    # tracks share: remembered, it builds up while nothing else measures the scale (a long
    # steady cruise in the dark, where tracks lag towards the image centre: rain seed 8 ran
    # off to 10 %, night seed 16 to 3 %, README)
    mono_fold_parallax_rad: float = 0.1
    # the pixel sigma is calibrated online from the newest keyframe's reprojection residuals
    # after each update (``LandmarkWindow._calibrate``), over this many (per axis, frames at
    # full light); 0: fixed at pixel_sigma_px. It settles at 0.25-0.32 px by day in the
    # simulator, 0.38-0.49 px at night, 0.17-0.27 px on KITTI 01, whether it starts from 0.25
    # or 1 px. Against the fixed 0.25 px, 60 s drives, ATE % median / worst: one camera
    # (`tracks`) day 1.38 / 2.56 -> 0.45 / 0.77 (seeds 5-8 0.57 / 0.74 -> 0.40 / 0.91), night
    # 1.88 / 4.20 -> 1.08 / 1.53 (1.17 / 6.47 -> 0.78 / 1.38), a chaotic front end whose
    # figures move with any change, but better in 7 of 8 of these
    calibration_residuals: int = 3000
    min_calibrated_sigma_px: float = 0.1
    max_calibrated_sigma_px: float = 2.0
    # residuals of points with fewer observations say little (their point fits them)
    calibration_min_observations: int = 3


class LandmarkWindow:
    """The window's landmarks; hands the smoother new factors, values and removals."""

    def __init__(self, camera_K, T_body_cam, baseline_m=0.0, config=None):
        """
        Set up for one camera or a rectified stereo pair.

        ``camera_K``: the rectified left camera's 3x3 matrix; ``T_body_cam``: its pose in the
        body frame; ``baseline_m`` > 0: a rectified stereo pair (right camera at +x B).
        """
        self.config = config or LandmarkConfig()
        K = np.asarray(camera_K, float)
        self.K = K
        self._K_inv = np.linalg.inv(K)
        self.calibration = gtsam.Cal3_S2(K[0, 0], K[1, 1], 0.0, K[0, 2], K[1, 2])
        self.stereo_calibration = gtsam.Cal3_S2Stereo(K[0, 0], K[1, 1], 0.0, K[0, 2],
                                                      K[1, 2], max(baseline_m, 1e-9))
        self.baseline_m = baseline_m
        self.body_cam = gtsam.Pose3(np.asarray(T_body_cam, float))
        # (sigma, darkness, Tukey or not, mono, stereo): the robust models of the frame observed
        self._noise = None
        self.counts = {'landmarks': 0, 'observations': 0, 'gated': 0}
        self._serial = 0  # the next point's key L(n)
        # the last |full-light reprojection residuals| (px, per axis), a ring: the camera's
        # pixel noise, calibrated (``pixel_sigma_px``); kept across resets
        self._residuals = np.empty(max(self.config.calibration_residuals, 1))
        self._written = 0  # residuals written in all (the ring's next slot: this modulo its size)
        self.pixel_sigma_px = self.config.pixel_sigma_px
        self.clear()

    @property
    def stereo(self):
        """Whether points start from stereo depths (a rectified pair), not triangulation."""
        return self.baseline_m > 0

    def _uses_tukey(self, darkness, settled=True):
        """Whether a frame's observations take Tukey: a stereo rig, full light, settled."""
        lit = darkness <= 1.0  # the frame's darkness did not inflate its sigma
        return self.stereo and lit and settled and self.config.stereo_tukey_c > 0

    def _robust(self, unit, tukey):
        kernel = (gtsam.noiseModel.mEstimator.Tukey.Create(self.config.stereo_tukey_c) if tukey
                  else gtsam.noiseModel.mEstimator.Huber.Create(self.config.huber_k))
        return gtsam.noiseModel.Robust.Create(kernel, unit)

    def clear(self):
        """Forget every landmark (a new smoother starts)."""
        self._points = {}     # track id -> world position estimate (3,)
        self._keys = {}       # track id -> its point's key L(n)
        self._first = {}      # track id -> keyframe of its point's first observation
        self._pending = {}    # track id -> [(k, u, v, camera pose in world)] before a point
        self._priors = {}     # track id -> smoother slot of its live point's prior
        self._slots = {}      # track id -> [(keyframe, smoother slot)] of its observations
        self._retired = {}    # key -> (first keyframe, prior slot) of a retired stereo point
        self._stereo = set()  # track ids whose point started from a stereo depth
        self._placed = []     # (track id, keyframe or None for a prior, measurement) per factor
        self._observed = set()
        self._ended = set()   # track ids gated out: never used again
        self._keyframes = 0   # keyframes observed since the window started (Tukey after some)
        self._newest = None   # (keyframe, [(track id, u, v)]) of its observations at full light
        self._centres = {}    # keyframe -> its camera's world position when observed

    def __len__(self):
        """Return the number of live points."""
        return len(self._points)

    def __contains__(self, track_id):
        return track_id in self._points

    def observed(self, index):
        return index in self._observed

    def observe(self, index, tracked, T_world_body):
        """
        Factors and new values for keyframe ``index``'s tracks (a TrackedFrame) at that pose.

        Returns (factors, values, [(point key, keyframe whose time it is stamped with)]):
        a point from a stereo depth carries its first keyframe's time, so that the smoother
        marginalises it with that keyframe; a monocular one its newest observation's.
        """
        self._observed.add(index)
        self._keyframes += 1
        if self._ended and len(tracked):
            oldest = int(tracked.ids.min())  # ids only grow: an older one never comes back
            self._ended = {i for i in self._ended if i >= oldest}
        T_world_cam = gtsam.Pose3(np.asarray(T_world_body, float)).compose(self.body_cam)
        self._centres[index] = T_world_cam.translation()
        if tracked.darkness > self.config.max_darkness:  # before any point starts
            return [], gtsam.Values(), []
        sigma = self.pixel_sigma_px * tracked.darkness
        settled = self._keyframes > self.config.tukey_after_keyframes
        tukey = self._uses_tukey(tracked.darkness, settled)
        if self._noise is None or self._noise[:3] != (sigma, tracked.darkness, tukey):
            self._noise = (sigma, tracked.darkness, tukey, *(self._robust(
                gtsam.noiseModel.Isotropic.Sigma(dim, sigma), tukey) for dim in (2, 3)))
        factors, values, seen = [], gtsam.Values(), []
        new, lit = [], []
        ids = tracked.ids.tolist()
        # gating and stereo depths per frame in numpy, not per point through GTSAM: this
        # method was 4 of the smoother stage's 19 ms of CPU (median, session 17), now 2
        consistent = self._consistent(ids, tracked.points, T_world_cam, sigma)
        matched = self._stereo_matched(tracked)
        depths = self._from_disparity(tracked, matched, T_world_cam)
        rows = zip(ids, tracked.points.tolist(), tracked.ages.tolist(), strict=True)
        for i, (track_id, (u, v), age) in enumerate(rows):
            if track_id in self._ended:
                continue
            if track_id not in self._points:
                # a young track's stereo depth may be noise's: it waits as one camera's
                stereo = depths[i] is not None and age >= self.config.min_track_age
                new.append((track_id, u, v, tracked.right_x[i] if stereo else None,
                            depths[i] if stereo else None))
            elif consistent[i]:
                right_u = float(tracked.right_x[i]) if matched[i] else None
                factors.append(self._factor(index, track_id, u, v, right_u))
                seen.append(self._stamp(track_id, index))
                lit.append((track_id, u, v))
        # the points seen now, not all in the window, count against the cap: on KITTI's highway
        # tracks end within frames, and points of ended tracks would starve the new ones
        chosen = new[:max(0, self.config.max_points - len(seen))]
        apart = self._wait_for_parallax([c for c in chosen if c[4] is None], index, T_world_cam)
        for track_id, u, v, right_u, depth in chosen:
            if depth is None and track_id not in apart:
                continue  # waits on, for parallax
            if self._start(track_id, index, u, v, right_u, depth, T_world_cam, values, factors):
                seen.append(self._stamp(track_id, index))
        self.counts['landmarks'] = len(self._points)
        self.counts['observations'] = len(factors)
        if tracked.darkness <= 1.0:
            self._newest = (index, lit)
        return factors, values, seen

    def _stamp(self, track_id, index):
        key = self._keys[track_id]
        return key, self._first[track_id] if track_id in self._stereo else index

    def _start(self, track_id, index, u, v, right_u, point, T_world_cam, values, factors):
        """
        Create the track's point if its depth is known now; return whether it was.

        ``point``: its world position from a stereo depth (``right_u``), or None: then
        triangulated from its observations waiting in ``_pending``.
        """
        if point is None:  # its rays are far enough apart (``_wait_for_parallax``)
            pending = self._pending[track_id]
            try:
                point = self._triangulate(pending)
            except RuntimeError:  # the rays meet behind the cameras, or hardly meet
                # with a stereo rig such a track (no usable disparity) ends: on a 1000 s
                # drive's sparse stretch, tracks that failed on every keyframe made 12,100
                # raises in 720 keyframes, 8.4 -> 4.9 ms of the smoother stage (median), and
                # ending them left the 60 s drives as they were (night 0.164 -> 0.168 %).
                # One camera's waits on: its early poses are unsure, and ending took its
                # worst day drive from 0.91 to 3.6 %
                if self.stereo:
                    del self._pending[track_id]
                    self._ended.add(track_id)
                return False
            if point is None:
                return False
            observations = [(k, pu, pv, None) for k, pu, pv, _, _ in pending]
            del self._pending[track_id]
        else:
            observations = [(index, u, v, right_u)]
            self._pending.pop(track_id, None)
            self._stereo.add(track_id)
        self._points[track_id] = point
        self._keys[track_id] = key = L(self._serial)
        self._serial += 1  # never reused, not even after a reset: keys stay unique
        self._first[track_id] = observations[0][0]
        distance = float(np.linalg.norm(point - T_world_cam.translation()))
        values.insert(key, point)
        factors.append(gtsam.PriorFactorPoint3(
            key, point, gtsam.noiseModel.Isotropic.Sigma(
                3, self.config.prior_sigma_m + distance)))
        self._placed.append((track_id, None, None))
        for k, pu, pv, pr in observations:
            factors.append(self._factor(k, track_id, pu, pv, pr))
        return True

    def _factor(self, index, track_id, u, v, right_u):
        measurement = (u, v, right_u, *self._noise[:2])  # ..., sigma, darkness
        self._placed.append((track_id, index, measurement))
        return self._projection(index, self._keys[track_id], measurement, self._noise[3:])

    def _projection(self, index, key, measurement, models):
        """Return one observation's factor; ``models``: the (mono, stereo) noise to use."""
        u, v, right_u = measurement[:3]
        if right_u is None:
            return gtsam.GenericProjectionFactorCal3_S2(
                np.array([u, v]), models[0], X(index), key, self.calibration, False, False,
                self.body_cam)
        return gtsam.GenericStereoFactor3D(
            gtsam.StereoPoint2(u, right_u, v), models[1], X(index), key,
            self.stereo_calibration, False, False, self.body_cam)

    def _folded(self, key, observations):
        """
        Return the factors with which a retiring point's observations enter the prior.

        Their sigma grows with the root of their number: one track's errors are correlated
        from frame to frame (KLT follows its patch's drift), so its n observations are worth
        about one, not n. Folded in at face value, the 60 s dusk and night drives' position
        NEES reached 64 and 104.
        """
        scale = self.config.fold_sigma_scale * np.sqrt(len(observations))
        folded, models = [], {}  # (sigma, dimension) -> its robust model, made once
        for index, _, measurement in observations:
            dim = 2 if measurement[2] is None else 3
            sigma = measurement[3] * scale
            model = models.get((sigma, dim))
            if model is None:
                model = models[sigma, dim] = self._robust(
                    gtsam.noiseModel.Isotropic.Sigma(dim, sigma), self._uses_tukey(measurement[4]))
            folded.append(self._projection(index, key, measurement, (model, model)))
        return folded

    def _stereo_matched(self, tracked):
        """Return which tracks have a usable stereo match (enough disparity), per track."""
        if not self.stereo:
            return np.zeros(len(tracked), bool)
        with np.errstate(invalid='ignore'):  # NaN: no match
            return np.isfinite(tracked.right_x) & (tracked.points[:, 0] - tracked.right_x
                                                   >= self.config.min_disparity_px)

    def _from_disparity(self, tracked, matched, T_world_cam):
        """Return each track's world point from its stereo depth, or None (per track)."""
        depths = [None] * len(tracked)
        rows = np.flatnonzero(matched)
        if not len(rows):
            return depths
        p_cam = points_from_disparity(self.K, self.baseline_m, tracked.points[rows],
                                      tracked.right_x[rows])
        near = (p_cam[:, 2] > 0) & (p_cam[:, 2] < self.config.max_distance_m)
        T = T_world_cam.matrix()
        world = p_cam @ T[:3, :3].T + T[:3, 3]
        for row, point, ok in zip(rows.tolist(), world, near.tolist(), strict=True):
            if ok:
                depths[row] = point
        return depths

    def _wait_for_parallax(self, waiting, index, T_world_cam):
        """
        Note each waiting track's observation; return the ids whose rays are now far apart.

        ``waiting``: (track id, u, v, ...) of tracks without a depth. The first and newest
        observation's rays are compared for all tracks at once: on a drive's sparse stretch
        (a stereo rig's far tracks without a usable disparity) the check one track at a time
        was 2 of the smoother stage's 8.4 ms a keyframe (median).
        """
        if not waiting:
            return set()
        uv1 = np.array([(u, v, 1.0) for _, u, v, *_ in waiting])
        rays = uv1 @ self._K_inv.T @ T_world_cam.rotation().matrix().T
        first = []
        for (track_id, u, v, *_), ray in zip(waiting, rays, strict=True):
            pending = self._pending.setdefault(track_id, [])
            pending.append((index, u, v, T_world_cam, ray))
            first.append(pending[0][4])
        first = np.array(first)
        cos = np.sum(first * rays, 1) / (np.linalg.norm(first, axis=1)
                                         * np.linalg.norm(rays, axis=1))
        apart = np.arccos(np.clip(cos, -1.0, 1.0)) >= self.config.min_parallax_rad
        return {w[0] for w, ok in zip(waiting, apart.tolist(), strict=True) if ok}

    def _triangulate(self, pending):
        """Triangulate the first and newest observation (rays far enough apart), or None."""
        (_, u0, v0, pose0, _), (_, u1, v1, pose1, _) = pending[0], pending[-1]
        point = gtsam.triangulatePoint3([pose0, pose1], self.calibration,
                                        [np.array([u0, v0]), np.array([u1, v1])], 1e-9, True)
        for pose in (pose0, pose1):
            depth = pose.transformTo(point)[2]
            if not 0 < depth < self.config.max_distance_m:
                return None
        return point

    def _consistent(self, ids, points, T_world_cam, sigma):
        """
        Gate each track's observation against its point's projection (per track, a bool).

        A far miss ends the track; a track without a point (or ended) is not consistent.
        """
        rows = [i for i, t in enumerate(ids) if t in self._points and t not in self._ended]
        consistent = np.zeros(len(ids), bool)
        if not rows:
            return consistent
        uv, ahead = self._project(np.array([self._points[ids[i]] for i in rows]), T_world_cam)
        miss = np.hypot(uv[:, 0] - points[rows, 0], uv[:, 1] - points[rows, 1])
        ok = ahead & (miss <= self.config.gate_px * sigma)
        consistent[rows] = ok
        for i in np.asarray(rows)[~ok].tolist():
            self._ended.add(ids[i])
        self.counts['gated'] += int((~ok).sum())
        return consistent

    def _project(self, world, T_world_cam):
        """Return the pixels (N, 2) of world points (N, 3) and which of them lie ahead."""
        T = T_world_cam.matrix()
        p_cam = (world - T[:3, 3]) @ T[:3, :3]  # R^T (p - t), row by row
        ahead = p_cam[:, 2] > 0
        z = np.where(ahead, p_cam[:, 2], 1.0)
        uv = np.stack([p_cam[:, 0] / z, p_cam[:, 1] / z, np.ones(len(z))], 1) @ self.K.T
        return uv[:, :2], ahead

    def placed(self, slots):
        """Remember the smoother slots of the factors handed out last (in their order)."""
        for (track_id, index, measurement), slot in zip(self._placed, slots, strict=True):
            if index is None:
                self._priors[track_id] = slot
            else:
                self._slots.setdefault(track_id, []).append((index, slot, measurement))
        self._placed = []

    def leaving(self, first_kept, marginalised):
        """
        Return (slots to remove, factors to add) before the smoother's next update.

        For the points whose first observation is older than keyframe ``first_kept``. A
        point from a stereo depth retires: its observations are removed and come back, less
        certain, as factors to add (``_folded``) on the same point, which takes no new ones
        (its track may start a new point). It stays until the smoother drops its first
        keyframe (one of ``marginalised``, the keyframes the next update drops; its stamp
        says so), and leaves with it, its prior removed. GTSAM's fixed-lag smoother raised
        from its variable index when points were marginalised before their keyframes.

        A monocular point loses its observations older than ``first_kept`` and is forgotten
        once none is left (it leaves, with its prior alone, by its stamp). If it goes on and
        is seen under a wide angle (``_wide``), the lost ones come back folded in, as a
        stereo point's, on the same point: they leave with their keyframes. Marginalised at
        any angle, such points locked wrong depths into the prior (day, one camera: the
        accelerometer bias ran off, 12.9 m ATE against 0.22 m), and restarting their tracks
        waited for parallax again (0.68 m).
        """
        slots, folded = [], []
        for track_id in [t for t, k in self._first.items() if k < first_kept]:
            observations = self._slots.pop(track_id, [])
            if track_id in self._stereo:
                key = self._keys[track_id]
                slots += [slot for _, slot, _ in observations]
                folded += self._folded(key, observations)
                self._retired[key] = (self._first[track_id], self._priors.pop(track_id, None))
            else:
                old = [o for o in observations if o[0] < first_kept]
                kept = [o for o in observations if o[0] >= first_kept]
                slots += [slot for _, slot, _ in old]
                if kept:
                    if old and self._wide(track_id, old[0][0], kept[-1][0]):
                        folded += self._folded(self._keys[track_id], old)
                    self._slots[track_id] = kept
                    self._first[track_id] = min(k for k, _, _ in kept)
                    continue
                self._priors.pop(track_id, None)
            self._forget(track_id)
        self._centres = {k: c for k, c in self._centres.items() if k >= first_kept}
        for key, (first, prior) in list(self._retired.items()):
            if first in marginalised:
                del self._retired[key]
                slots += [prior] if prior is not None else []
        self._observed = {k for k in self._observed if k >= first_kept}
        for track_id, pending in list(self._pending.items()):
            pending = [o for o in pending if o[0] >= first_kept]
            if pending:
                self._pending[track_id] = pending
            else:
                del self._pending[track_id]
        return slots, folded

    def _wide(self, track_id, oldest, newest):
        """Whether keyframes ``oldest`` and ``newest`` see the point this far apart (config)."""
        if oldest not in self._centres or newest not in self._centres:
            return False  # not observed through ``observe`` (never, as the window is used)
        point = np.asarray(self._points[track_id], float)
        a, b = point - self._centres[oldest], point - self._centres[newest]
        cos = a @ b / max(float(np.linalg.norm(a) * np.linalg.norm(b)), 1e-12)
        return float(np.arccos(np.clip(cos, -1.0, 1.0))) >= self.config.mono_fold_parallax_rad

    def _forget(self, track_id):
        """Drop a leaving point's bookkeeping: its track may start another."""
        self._stereo.discard(track_id)
        del self._first[track_id], self._points[track_id], self._keys[track_id]

    def refresh(self, estimate):
        """
        Take the points' positions from the smoother's solution (for gating and starts).

        Then calibrate the pixel sigma from the newest keyframe's residuals in that solution.
        """
        for track_id, key in self._keys.items():
            if estimate.exists(key):
                self._points[track_id] = estimate.atPoint3(key)
        if self._newest is not None and self.config.calibration_residuals > 0:
            self._calibrate(estimate, *self._newest)
        self._newest = None

    def _calibrate(self, estimate, index, observations):
        """
        Add keyframe ``index``'s residuals (px) and set the pixel sigma from all kept.

        Robust scale (1.4826 x the median absolute residual), so that the far matches the
        kernels are for do not inflate it. A residual of a point with n observations is
        scaled by sqrt(n / (n - 1)): the point moved to fit it, by about 1/n of it.
        """
        c = self.config
        rows = [(self._points[t], u, v, len(self._slots.get(t, ()))) for t, u, v in observations
                if t in self._points]
        rows = [row for row in rows if row[3] >= c.calibration_min_observations]
        if not rows or not estimate.exists(X(index)):
            return
        uv, ahead = self._project(np.array([row[0] for row in rows]),
                                  estimate.atPose3(X(index)).compose(self.body_cam))
        measured = np.array([row[1:3] for row in rows])
        n = np.array([row[3] for row in rows], float)[ahead, None]
        residual = (uv[ahead] - measured[ahead]) * np.sqrt(n / (n - 1))
        new = np.abs(residual).ravel()[-len(self._residuals):]
        slots = (self._written + np.arange(len(new))) % len(self._residuals)
        self._residuals[slots] = new
        self._written += len(new)
        kept = self._residuals[:min(self._written, len(self._residuals))]
        if len(kept) >= min(_CALIBRATION_WARMUP, len(self._residuals)):
            scale = 1.4826 * float(np.median(kept))
            self.pixel_sigma_px = float(np.clip(scale, c.min_calibrated_sigma_px,
                                                c.max_calibrated_sigma_px))
