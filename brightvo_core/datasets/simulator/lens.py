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
A real lens for the simulated camera: the scene rendered through a plumb_bob distortion.

The renderer casts pinhole rays; a distorted image is the pinhole image looked up where each
distorted pixel's ray goes: ``ideal(K undistort(p))``. Barrel distortion (k1 < 0) sees more
than the pinhole of the same focal length, so the pinhole image is rendered on a wider canvas
that holds every distorted pixel's ray, then warped once per frame (before the sensor's
noise: the noise is the sensor's, not the lens's).
"""

from brightvo_core.camera import Camera
from brightvo_core.types import CameraIntrinsics
import cv2
import numpy as np

_MAX_CANVAS_GROWTH = 3.0


class Lens:
    """The distortion of ``intrinsics``: a pinhole ``canvas`` to render and its ``warp``."""

    def __init__(self, intrinsics):
        w, h = intrinsics.width, intrinsics.height
        u, v = np.meshgrid(np.arange(w, dtype=np.float64), np.arange(h, dtype=np.float64))
        ideal = Camera(intrinsics).undistort(np.stack([u.ravel(), v.ravel()], axis=1))
        lo = np.floor(ideal.min(axis=0)) - 2
        hi = np.ceil(ideal.max(axis=0)) + 2
        size = hi - lo + 1
        if np.any(size > _MAX_CANVAS_GROWTH * np.array([w, h])):
            raise ValueError(f'distortion {intrinsics.distortion} folds the image (the pinhole '
                             f'canvas would be {size[0]:.0f} x {size[1]:.0f} px)')
        self.canvas = CameraIntrinsics(int(size[0]), int(size[1]), intrinsics.fx,
                                       intrinsics.fy, intrinsics.cx - lo[0],
                                       intrinsics.cy - lo[1], frame_id=intrinsics.frame_id)
        self._map_x = (ideal[:, 0] - lo[0]).reshape(h, w).astype(np.float32)
        self._map_y = (ideal[:, 1] - lo[1]).reshape(h, w).astype(np.float32)

    def warp(self, canvas_image):
        """Return the distorted image (output size) of a pinhole image of the canvas."""
        return cv2.remap(canvas_image, self._map_x, self._map_y, cv2.INTER_LINEAR,
                         borderMode=cv2.BORDER_REPLICATE)
