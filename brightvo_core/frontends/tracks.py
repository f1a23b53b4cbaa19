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
The feature-track front end: tracks over many frames for the back end's landmarks.

It runs one brightvo_core.tracking.FeatureTracker over the stream and hands the smoother
each frame's TrackedFrame (``tracks``), which become landmarks there (3-D points with
projection factors, brightvo_core.backend.landmarks). The pair is (last keyframe, current):
every frame is tracked, and ``keyframe_cue`` tells the pipeline how far the views have moved
apart since the keyframe. The pair's motion is still estimated, from the same tracks, with the
classical solvers (essential matrix with one camera, PnP on the stereo depths of the earlier
frame with two): the smoother starts each keyframe from it, the still detector reads it, and
it stands in while too few landmarks exist.
"""

import collections

from brightvo_core.backend.landmarks import LandmarkWindow
from brightvo_core.tracking import FeatureTracker
import numpy as np

_RECENT_FRAMES = 64  # more than the longest keyframe interval holds at 30 Hz


class TrackFrontend:
    """RelativePoseEstimator that also keeps feature tracks (``tracks``, ``landmark_window``)."""

    name = 'tracks'

    def __init__(self, pairwise, tracker_config=None):
        """``pairwise``: the GeometricFrontend or StereoFrontend of the same cameras."""
        self.pairwise = pairwise
        self.metric = pairwise.metric
        self.stereo = pairwise.stereo
        self.tracker = FeatureTracker(pairwise.camera,
                                      pairwise.right_camera if self.stereo else None,
                                      tracker_config, pairwise.config.dark_level)
        self.counters = pairwise.counters
        self._pair = None  # (previous, current) TrackedFrame of the last estimate
        self._cue = None
        # the frames tracked lately, newest last: the last keyframe is among them
        self._recent = collections.deque(maxlen=_RECENT_FRAMES)
        self.window = None  # the LandmarkWindow handed to the smoother (for diagnostics)
        self._turn = None  # (t_prev_ns, t_cur_ns, R_prev_cur) of the raw left camera, gyro's

    @property
    def camera(self):
        return self.pairwise.camera

    @property
    def baseline_m(self):
        return self.pairwise.baseline_m if self.stereo else 0.0

    def landmark_window(self, T_body_cam, config=None):
        """Return the LandmarkWindow of these cameras (``T_body_cam``: the raw left camera's)."""
        T_raw_rect = np.eye(4)
        T_raw_rect[:3, :3] = self.camera.R.T  # x_rect = R x_raw
        self.window = LandmarkWindow(self.camera.K, np.asarray(T_body_cam) @ T_raw_rect,
                                     self.baseline_m, config)
        return self.window

    def tracks(self):
        """(previous, current) TrackedFrame of the last ``estimate``, or None."""
        return self._pair

    def keyframe_cue(self):
        """
        (parallax in rad, share of the previous frame's tracks still seen) of the last pair.

        The parallax is the tracks' median image motion over the focal length: how far apart
        the two views see the scene, which is what landmarks need to be measured.
        """
        return self._cue

    def expect_rotation(self, t_prev_ns, t_cur_ns, R_prev_cur):
        """
        Take the gyro's turn of the raw left camera between two frames, for the next ``estimate``.

        Used only when those are the frames tracked last and next (KLT's starting guess).
        """
        self._turn = (t_prev_ns, t_cur_ns, np.asarray(R_prev_cur, float))

    def _turn_into(self, current):
        turn, self._turn = self._turn, None
        if turn is None or not self._recent or (turn[0], turn[1]) != (
                self._recent[-1].t_ns, current.t_ns):
            return None
        return turn[2]

    def estimate(self, previous, current):
        """
        Track ``current`` and return its motion from ``previous``.

        ``previous`` may be any recently tracked frame (the last keyframe), not only the one
        before: tracks keep their ids, so the pair is matched by id.
        """
        last = next((f for f in reversed(self._recent) if f.t_ns == previous.t_ns), None)
        if last is None:
            self.tracker.reset()  # not a frame tracked lately: start again from it
            self._recent.clear()
            last = self.tracker.track(previous)
            self._recent.append(last)
        now = self.tracker.track(current, self._turn_into(current))
        self._recent.append(now)
        self._pair = (last, now)
        _, i0, i1 = np.intersect1d(last.ids, now.ids, assume_unique=True, return_indices=True)
        p0, p1 = last.points[i0], now.points[i1]
        flow = np.median(np.linalg.norm(p1 - p0, axis=1)) if len(i0) else 0.0
        self._cue = (float(flow) / self.camera.K[0, 0], len(i0) / max(len(last), 1))
        if self.stereo:
            depth = last.stereo[i0]
            points = self.pairwise.points_from_disparity(p0[depth], last.right_x[i0][depth])
            relative = self.pairwise.motion_from_points(previous, current, points, p1[depth],
                                                        last.darkness)
        else:
            relative = self.pairwise.motion_from_matches(previous, current, p0, p1,
                                                         last.darkness)
        return self.camera.to_raw(relative)
