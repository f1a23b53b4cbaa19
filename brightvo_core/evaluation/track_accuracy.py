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
How far a feature tracker's tracks lie from the true geometry, on frames with true depth.

Each track's corner is placed in the world from the true depth where the track begins, and
projected into each later frame by the true camera pose; the tracked position's offset from
that projection is the track's error in that frame. A corner whose depth is not smooth around
it (an occluding edge: it has no one depth) is left out. The errors are summarised by the
track's age, and along the ray from the principal point ("radial"): a track that lags behind
looming texture, as a car drives on, has a negative radial error, and a flow too short by it
reads to one camera as a slower car. A track that kept less than half of its true flow
(``short``) is one KLT held near where it was: along a forward drive's epipolar lines, where
no geometric check sees it.
"""

from dataclasses import dataclass

from brightvo_core.geometry import invert_transform
import numpy as np

_MIN_FLOW_PX = 3.0  # below this a track's share of its flow says little


@dataclass(frozen=True)
class TrackErrors:
    """Per observation of a track after its first frame, in one order."""

    ages: np.ndarray        # (N,) frames since its track began
    offsets_px: np.ndarray  # (N, 2) tracked minus true position, rectified pixels
    radial_px: np.ndarray   # (N,) the offset along the ray from the principal point
    flows_px: np.ndarray    # (N, 2) the true motion since its track began

    def kept(self):
        """Return per observation the share of its true flow it has: 1 all, nan under 3 px."""
        squared = np.einsum('ij,ij->i', self.flows_px, self.flows_px)
        along = np.einsum('ij,ij->i', self.offsets_px, self.flows_px)  # times the flow
        return np.where(squared >= _MIN_FLOW_PX ** 2, 1.0 + along / np.maximum(squared, 1e-18),
                        np.nan)

    def short(self):
        """Mask: observations that kept less than half of their true flow (of 3 px or more)."""
        kept = self.kept()
        return np.isfinite(kept) & (kept < 0.5)

    def summary(self, age_bins=((1, 2), (2, 4), (4, 8), (8, 16), (16, None))):
        """Per age bin [lo, hi): n, median |error|, share > 2 px, ``short``, ``kept``, radial."""
        rows = []
        short, kept = self.short(), self.kept()
        for lo, hi in age_bins:
            chosen = (self.ages >= lo) & (self.ages < (np.inf if hi is None else hi))
            if not chosen.any():
                continue
            error = np.linalg.norm(self.offsets_px[chosen], axis=1)
            rows.append({'ages': f'{lo}-{"" if hi is None else hi - 1}', 'n': int(chosen.sum()),
                         'median_px': float(np.median(error)),
                         'over_2px': float(np.mean(error > 2.0)),
                         'short': float(np.mean(short[chosen])),
                         'kept_median': _nanmedian(kept[chosen]),
                         'radial_median_px': float(np.median(self.radial_px[chosen]))})
        return rows


def track_errors(tracker, frames, K, pixel_centre=0.0, max_depth_m=150.0, smooth=0.02):
    """
    Track ``frames`` with ``tracker``; return the tracks' TrackErrors against the truth.

    ``frames``: (ImageFrame, true depth (H, W) in m with 0 for none, T_world_cam) in time
    order; ``K``: the rectified camera matrix the depth was rendered with; ``pixel_centre``:
    where that rendering casts a pixel's ray, in the tracker's pixels (OpenCV puts pixel c's
    centre at c: a renderer that casts it through c + 0.5 has 0.5). A corner starts a world
    point only where its 3x3 neighbourhood's depth varies by less than ``smooth`` of it.
    """
    K = np.asarray(K, float)
    K_inv = np.linalg.inv(K)
    world, start, ages, offsets, radial, flows = {}, {}, [], [], [], []
    for frame, depth, T_world_cam in frames:
        tracked = tracker.track(frame)
        T_cam_world = invert_transform(T_world_cam)
        for track_id, point, age in zip(tracked.ids.tolist(), tracked.points,
                                        tracked.ages.tolist(), strict=True):
            if age == 0:
                placed = place_corner(point + pixel_centre, depth, K_inv, max_depth_m, smooth)
                if placed is not None:
                    world[track_id] = T_world_cam[:3, :3] @ placed + T_world_cam[:3, 3]
                    start[track_id] = point.copy()
                continue
            if track_id not in world:
                continue
            p_cam = T_cam_world[:3, :3] @ world[track_id] + T_cam_world[:3, 3]
            if p_cam[2] <= 0.5:
                continue
            truth = (K @ p_cam)[:2] / p_cam[2] - pixel_centre
            offset = point - truth
            outward = truth + pixel_centre - K[:2, 2]
            ages.append(age)
            offsets.append(offset)
            radial.append(float(offset @ outward) / max(float(np.linalg.norm(outward)), 1e-6))
            flows.append(truth - start[track_id])
    return TrackErrors(np.array(ages, int), np.array(offsets, float).reshape(-1, 2),
                       np.array(radial, float), np.array(flows, float).reshape(-1, 2))


def _nanmedian(values):
    finite = values[np.isfinite(values)]
    return float(np.median(finite)) if len(finite) else float('nan')


def place_corner(uv, depth, K_inv, max_depth_m=150.0, smooth=0.02):
    """
    Return the camera-frame point at pixel ``uv`` (ray-casting pixels) by the true depth.

    None where the 3x3 neighbourhood's depth varies by ``smooth`` of it or more (a corner on
    an occluding edge has no one depth), is missing (sky) or lies beyond ``max_depth_m``.
    """
    col, row = int(uv[0]), int(uv[1])
    h, w = depth.shape
    if not (1 <= col < w - 1 and 1 <= row < h - 1):
        return None
    patch = depth[row - 1:row + 2, col - 1:col + 2]
    z = float(depth[row, col])
    if not 0 < z <= max_depth_m or patch.min() <= 0 or patch.max() - patch.min() > smooth * z:
        return None
    return K_inv @ np.array([uv[0], uv[1], 1.0]) * z
