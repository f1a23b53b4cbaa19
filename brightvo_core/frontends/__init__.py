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
Front ends: pairs of images -> relative camera motion with a covariance.

Everything the pipeline needs from a front end is ``RelativePoseEstimator``. The network
(vonet), the classical baseline and test doubles implement it.
"""

from typing import Protocol


class RelativePoseEstimator(Protocol):
    """Estimate T_cprev_ccur between two frames, or None when the pair gives no estimate."""

    name: str

    def estimate(self, previous, current):
        """Return a RelativePose (covariance in [rot, trans] order) or None."""


FRONTENDS = ('geometric', 'brightvo', 'tracks', 'hybrid')
# what `brightvo run` and the node use unless told: the classical feature tracks. On the
# simulated suite `hybrid` measures a little better, but its network is trained on simulated
# images only; `tracks` is the best front end that holds on real cameras (README, front ends).
DEFAULT_FRONTEND = 'tracks'
# those with classical geometry (they need the CameraInfo and use a right camera), and those
# that run the network (it loads before the first frame)
GEOMETRIC_FRONTENDS = ('geometric', 'tracks', 'hybrid')
NETWORK_FRONTENDS = ('brightvo', 'hybrid')


def build_frontend(name, left, right=None, T_left_right=None, network=None):
    """
    Build the named front end for these cameras (CameraIntrinsics; right None: one camera).

    ``geometric``: stereo when the right camera rectifies with the left one (a Tx in its P, or
    T_left_right, its pose in the left camera's frame), monocular otherwise (a warning says why
    a right camera was left out). ``brightvo``: ``network`` (a NetworkFrontend) on the left
    camera's undistorted images (as they come without ``left``). ``tracks``: the geometric
    front end's cameras with feature tracks over many frames (landmarks in the smoother).
    ``hybrid``: ``tracks`` and ``network`` on the left camera, each pose its own factor.
    """
    import logging

    from brightvo_core.camera import Camera, stereo_cameras
    from brightvo_core.errors import BrightVOError

    log = logging.getLogger(__name__)
    if name == 'brightvo':
        return network if left is None else network.with_camera(Camera(left))
    if name == 'hybrid':
        from brightvo_core.frontends.hybrid import HybridFrontend

        return HybridFrontend(build_frontend('tracks', left, right, T_left_right),
                              build_frontend('brightvo', left, network=network))
    if name == 'tracks':
        from brightvo_core.frontends.tracks import TrackFrontend

        return TrackFrontend(build_frontend('geometric', left, right, T_left_right))
    if name != 'geometric':
        raise BrightVOError(f'unknown front end {name!r} (one of {", ".join(FRONTENDS)})')
    from brightvo_core.frontends.geometric import GeometricFrontend
    from brightvo_core.frontends.stereo import StereoFrontend

    if right is not None and stereo_cameras(left, right, T_left_right) is not None:
        frontend = StereoFrontend(left, right, T_left_right)
        log.info('front end: stereo, baseline %.3f m%s', frontend.baseline_m,
                 '' if frontend.camera.identity else ' (rectified here)')
        return frontend
    if right is not None:
        log.warning('right camera %r left out: its CameraInfo has no baseline (Tx in P) and no '
                    'extrinsics relate it to the left camera', right.frame_id)
    log.info('front end: monocular (translation scale from the IMU)')
    return GeometricFrontend(left)
