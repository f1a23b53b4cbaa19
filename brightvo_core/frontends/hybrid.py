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
The hybrid front end: feature tracks and the network on the same frames, both in the graph.

The tracks (frontends.tracks) give landmarks and the classical pair pose, as with ``tracks``;
the network gives its own metric relative pose, which the smoother adds as a separate factor
with the network's covariance (``network_pose``). So the smoother weighs the two; where the
tracks find no motion (headlights only) the network's pose is the visual measurement, and
with one camera it gives the scale that two-view geometry lacks.

The network runs on consecutive frames, the pairs it was trained on, once per frame; the
pair the pipeline asks for is (last keyframe, current), so its motions are chained from the
keyframe, their covariances composed.

In a frame lit only by headlights the landmark window observes nothing: the network carries
there, and the few stereo points of such frames (most corners are sensor noise) only swung
the window. Midnight drives 400-405 (60 s, scale 0.5, shipped checkpoint): the smoother's
estimate moved by 1-10 m an update on drive 402 (0.1-0.7 m without them), and the ATE was
worse on all six (mean 3.76 against 3.60 m); on the suite's (seed 1) better, 8.96 against
9.82 m, but with 107 jumps of over 1 m beyond the odom's step against none.
"""

import dataclasses

from brightvo_core.backend.landmarks import LandmarkConfig
from brightvo_core.geometry import compose_with_covariance
from brightvo_core.types import RelativePose

_MAX_DARKNESS = 1.0  # LandmarkConfig.max_darkness: lit frames only


class HybridFrontend:
    """RelativePoseEstimator with tracks (as TrackFrontend) plus the network's pose."""

    name = 'hybrid'
    metric = True  # the network measures translation with its length
    learned = True  # its poses' scale errs slowly (RelativePose.learned)

    def __init__(self, tracks, network):
        """``tracks``: a TrackFrontend; ``network``: a NetworkFrontend on the same left camera."""
        self.geometric = tracks
        self.network = network
        self.stereo = tracks.stereo
        self.counters = tracks.counters
        self.counters.setdefault('frames the network carried', 0)
        self.tracks = tracks.tracks
        self.keyframe_cue = tracks.keyframe_cue
        self.expect_rotation = tracks.expect_rotation
        self._last = None  # the frame the network saw last
        self._chained = None  # the network's RelativePose from the keyframe to self._last
        self._network_pose = None

    @property
    def camera(self):
        return self.geometric.camera

    @property
    def baseline_m(self):
        return self.geometric.baseline_m

    def landmark_window(self, T_body_cam, config=None):
        """Return the tracks' LandmarkWindow, blind in headlight-only frames (module docstring)."""
        config = dataclasses.replace(config or LandmarkConfig(), max_darkness=_MAX_DARKNESS)
        return self.geometric.landmark_window(T_body_cam, config)

    def network_pose(self):
        """
        Return the network's RelativePose of the last pair, when ``estimate`` did not return it.

        None when the network gave nothing or when ``estimate`` returned it (the tracks found
        no motion): one measurement is never in the graph twice.
        """
        return self._network_pose

    def estimate(self, previous, current):
        """Return the tracks' motion ``previous`` (a keyframe) -> ``current``, else the net's."""
        geometric = self.geometric.estimate(previous, current)
        network = self._network_since(previous, current)
        self._network_pose = network if geometric is not None else None
        if geometric is None and network is not None:
            self.counters['frames the network carried'] += 1
        return geometric if geometric is not None else network

    def _network_since(self, keyframe, current):
        """Return the network's motion keyframe -> current, chained over consecutive frames."""
        last, chained = self._last, self._chained
        self._last = current
        if last is not None and last.t_ns == keyframe.t_ns:
            chained = self.network.estimate(last, current)
        elif (last is not None and chained is not None and chained.t_prev_ns == keyframe.t_ns
              and chained.t_cur_ns == last.t_ns < current.t_ns):
            step = self.network.estimate(last, current)
            chained = None if step is None else _chain(chained, step)
        else:  # a restart, or the chain broke: the pair itself
            chained = self.network.estimate(keyframe, current)
        self._chained = chained
        return chained


def _chain(first, second):
    """Return the RelativePose of two consecutive ones (first's start to second's end)."""
    T, cov = compose_with_covariance(first.T_cprev_ccur, first.covariance_rot_trans,
                                     second.T_cprev_ccur, second.covariance_rot_trans)
    return RelativePose(first.t_prev_ns, second.t_cur_ns, T, cov,
                        learned=first.learned and second.learned)
