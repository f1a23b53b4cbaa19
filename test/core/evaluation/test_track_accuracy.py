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

"""The tracks' errors against true geometry: the measure itself, on a scene made here."""

from brightvo_core.evaluation.track_accuracy import track_errors
from brightvo_core.geometry import make_transform
from brightvo_core.tracking import TrackedFrame
import numpy as np

K = np.array([[300.0, 0.0, 160.0], [0.0, 300.0, 120.0], [0.0, 0.0, 1.0]])
WALL_M = 10.0  # a fronto-parallel wall ahead: every pixel as deep


class ReplayTracker:
    """Stands in for a tracker (the measure's input): reports the given pixels per frame."""

    def __init__(self, points_per_frame):
        self._frames = iter(points_per_frame)

    def track(self, frame):
        points, age = next(self._frames)
        n = len(points)
        return TrackedFrame(frame, np.arange(n), points, points, np.full(n, np.nan),
                            np.full(n, age))


def errors_of(offset_px, centre):
    """
    Two frames 1 m apart towards the wall; the second frame's tracks ``offset_px`` outward.

    ``centre``: where the scene's pixels are cast (the pixel convention, track_errors').
    """
    world = np.array([[-2.0, -1.0, WALL_M], [3.0, 1.5, WALL_M], [1.0, -2.0, WALL_M]])
    poses = [make_transform(np.eye(3), [0.0, 0.0, z]) for z in (0.0, 1.0)]
    tracked = []
    for age, T in enumerate(poses):
        p = world - T[:3, 3]
        cast = (p @ K.T)[:, :2] / p[:, 2:]  # where the scene puts them
        outward = cast - K[:2, 2]
        outward /= np.linalg.norm(outward, axis=1, keepdims=True)
        tracked.append((cast - centre + age * offset_px * outward, age))
    depths = [np.full((240, 320), WALL_M - T[2, 3]) for T in poses]
    return track_errors(ReplayTracker(tracked), zip((0, 1), depths, poses, strict=True), K,
                        centre)


def test_true_tracks_have_no_error_in_either_pixel_convention():
    for centre in (0.0, 0.5):
        errors = errors_of(0.0, centre)
        assert errors.ages.tolist() == [1, 1, 1]
        np.testing.assert_allclose(errors.offsets_px, 0.0, atol=1e-9)


def test_a_lagging_track_has_a_negative_radial_error():
    errors = errors_of(-0.7, 0.5)
    np.testing.assert_allclose(errors.radial_px, -0.7, atol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(errors.offsets_px, axis=1), 0.7, atol=1e-9)
    row, = errors.summary()
    assert (row['ages'], row['n'], row['over_2px']) == ('1-1', 3, 0.0)
    assert abs(row['radial_median_px'] + 0.7) < 1e-9


def test_a_track_held_where_it_began_is_short_of_its_flow():
    """The wall looms by 10/9 over the second frame: each true flow is a ninth of its radius."""
    true = errors_of(0.0, 0.5)
    radius = np.linalg.norm(np.array([[-2.0, -1.0], [3.0, 1.5], [1.0, -2.0]]) * 30.0, axis=1)
    np.testing.assert_allclose(np.linalg.norm(true.flows_px, axis=1), radius / 9, rtol=1e-9)
    assert not true.short().any()
    held = errors_of(-1.0, 0.5)  # 1 px short of 7.5-11 px: it kept most of the flow
    assert not held.short().any()
    flows = np.linalg.norm(true.flows_px, axis=1)
    stuck = errors_of(-0.6 * flows[:, None], 0.5)  # each kept 40 % of its flow
    assert stuck.short().all()
    np.testing.assert_allclose(stuck.kept(), 0.4, atol=1e-9)
    row, = stuck.summary()
    assert row['short'] == 1.0 and abs(row['kept_median'] - 0.4) < 1e-9


def test_a_corner_on_a_depth_edge_starts_no_point():
    world_edge = np.full((240, 320), WALL_M)
    world_edge[:, 200:] = 30.0  # a farther wall beside
    tracked = [(np.array([[199.5, 120.0], [100.0, 120.0]]), 0),
               (np.array([[199.5, 120.0], [100.0, 120.0]]), 1)]
    poses = [np.eye(4), np.eye(4)]
    errors = track_errors(ReplayTracker(tracked), zip((0, 1), [world_edge] * 2, poses,
                                                      strict=True), K)
    assert errors.ages.tolist() == [1]  # only the corner inside the near wall
