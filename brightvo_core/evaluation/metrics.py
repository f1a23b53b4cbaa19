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
Odometry metrics with one protocol: ``metric.compute(est, ref) -> MetricResult``.

Both trajectories must already correspond pose by pose (see association.associate).
Definitions follow evo (APE, RPE) and the KITTI odometry devkit (t_rel, r_rel).
"""

from dataclasses import dataclass, field
import itertools

from brightvo_core.errors import EvaluationError
from brightvo_core.evaluation.alignment import align
from brightvo_core.geometry import invert_transform, relative_transform, rotation_angle_rad
import numpy as np

KITTI_SEGMENT_LENGTHS_M = (100, 200, 300, 400, 500, 600, 700, 800)
KITTI_FIRST_FRAME_STEP = 10


@dataclass(frozen=True)
class ErrorStatistics:
    """Summary of a set of non-negative errors: evo's figures (its min, max: minimum, maximum)."""

    rmse: float
    mean: float
    median: float
    std: float
    minimum: float
    maximum: float
    sse: float
    n: int

    @classmethod
    def of(cls, errors):
        errors = np.asarray(errors, dtype=float)
        if errors.size == 0:
            nan = float('nan')
            return cls(nan, nan, nan, nan, nan, nan, nan, 0)
        sse = float(np.sum(errors ** 2))
        return cls(rmse=float(np.sqrt(sse / errors.size)), mean=float(np.mean(errors)),
                   median=float(np.median(errors)), std=float(np.std(errors)),
                   minimum=float(np.min(errors)),
                   maximum=float(np.max(errors)), sse=sse,
                   n=int(errors.size))


@dataclass(frozen=True)
class MetricResult:
    """Errors of one metric (one value per pose, pair or segment) and their statistics."""

    name: str
    unit: str
    errors: np.ndarray
    stats: ErrorStatistics
    details: dict = field(default_factory=dict)


def _check_pairs(est, ref):
    if len(est) != len(ref):
        raise EvaluationError(f'metrics need corresponding poses: {len(est)} estimated vs '
                              f'{len(ref)} reference (associate them first)')
    if len(est) < 2:
        raise EvaluationError(f'metrics need at least 2 poses, got {len(est)}')


class AbsoluteTrajectoryError:
    """ATE: position error after aligning the estimate ('se3', 'sim3' or 'none')."""

    def __init__(self, alignment='se3'):
        self.alignment = alignment

    def compute(self, est, ref):
        _check_pairs(est, ref)
        aligned, T_ref_est, scale = align(est, ref, self.alignment)
        errors = np.linalg.norm(aligned.positions - ref.positions, axis=1)
        return MetricResult('ate', 'm', errors, ErrorStatistics.of(errors),
                            {'alignment': self.alignment, 'scale': scale,
                             'T_ref_est': T_ref_est.tolist()})


def pairs_by_frames(n, delta):
    """Index pairs (i, i + delta) for every i."""
    delta = int(delta)
    first = np.arange(0, max(n - delta, 0))
    return np.stack([first, first + delta], axis=1)


def pairs_by_distance(positions, delta_m):
    """
    Consecutive index pairs each spanning at least ``delta_m`` of path (evo's definition).

    Walking the path from the first pose, an index is kept whenever the distance travelled
    since the last kept index reaches delta_m; pairs join consecutive kept indices.
    """
    steps = np.linalg.norm(np.diff(positions, axis=0), axis=1)
    kept, travelled = [], 0.0
    for i, step in enumerate(steps, start=1):
        travelled += step
        if travelled >= delta_m:
            kept.append(i)
            travelled = 0.0
    return np.array(list(itertools.pairwise(kept)), dtype=int).reshape(-1, 2)


class RelativePoseError:
    """
    RPE: error of the relative motion over pose pairs, translation (m) and rotation (deg).

    E = (Q_i^-1 Q_j)^-1 (P_i^-1 P_j) with Q the reference and P the estimate; pairs are
    ``delta`` frames apart or consecutive stretches of ``delta`` metres of path. As in evo, the
    metre stretches are measured along the estimate (its stored results match only that way).
    """

    def __init__(self, delta=1, unit='frames'):
        if unit not in ('frames', 'm'):
            raise EvaluationError(f'RPE unit must be frames or m, got {unit!r}')
        self.delta = delta
        self.unit = unit

    def pairs(self, est):
        if self.unit == 'frames':
            return pairs_by_frames(len(est), self.delta)
        return pairs_by_distance(est.positions, float(self.delta))

    def compute(self, est, ref):
        """Return (translation result in m, rotation result in deg)."""
        _check_pairs(est, ref)
        pairs = self.pairs(est)
        if len(pairs) == 0:
            raise EvaluationError(f'no pose pairs {self.delta} {self.unit} apart in a '
                                  f'trajectory of {len(ref)} poses')
        trans, rot = np.empty(len(pairs)), np.empty(len(pairs))
        for k, (i, j) in enumerate(pairs):
            E = (invert_transform(relative_transform(ref.poses[i], ref.poses[j]))
                 @ relative_transform(est.poses[i], est.poses[j]))
            trans[k] = np.linalg.norm(E[:3, 3])
            rot[k] = np.degrees(rotation_angle_rad(E[:3, :3]))
        details = {'delta': self.delta, 'unit': self.unit, 'pairs': pairs}
        return (MetricResult('rpe_trans', 'm', trans, ErrorStatistics.of(trans), details),
                MetricResult('rpe_rot', 'deg', rot, ErrorStatistics.of(rot), details))


def _devkit_distances(positions):
    # The devkit accumulates path length in 32-bit floats; doing the same keeps the segment
    # ends (and so the figures) identical to its output.
    steps = np.sqrt(np.sum(np.diff(positions, axis=0).astype(np.float32) ** 2, axis=1,
                           dtype=np.float32), dtype=np.float32)
    return np.concatenate([np.zeros(1, np.float32), np.cumsum(steps, dtype=np.float32)])


class KittiOdometryError:
    """
    The KITTI odometry benchmark's t_rel (%) and r_rel (deg / 100 m).

    As the devkit (evaluate_odometry.cpp) defines them: from every 10th frame, for each
    segment length 100..800 m, take the first frame whose path distance exceeds the start's
    by more than the length; the segment's errors are ||t(E)|| / length and angle(E) / length
    with E = (P_first^-1 P_last)^-1 (Q_first^-1 Q_last); the results average all segments.
    """

    def __init__(self, lengths_m=KITTI_SEGMENT_LENGTHS_M, step=KITTI_FIRST_FRAME_STEP):
        self.lengths_m = tuple(lengths_m)
        self.step = int(step)

    def segments(self, ref):
        """(first, last, length) for every devkit segment of the reference path."""
        distances = _devkit_distances(ref.positions)
        segments = []
        for first in range(0, len(ref), self.step):
            for length in self.lengths_m:
                # devkit: the first frame with dist[i] > dist[first] + length
                bound = np.float32(distances[first] + np.float32(length))
                last = int(np.searchsorted(distances, bound, side='right'))
                if last < len(ref):
                    segments.append((first, last, length))
        return segments

    def compute(self, est, ref):
        """Return (t_rel result in %, r_rel result in deg/100 m), one error per segment."""
        _check_pairs(est, ref)
        segments = self.segments(ref)
        t_err, r_err = np.empty(len(segments)), np.empty(len(segments))
        for k, (first, last, length) in enumerate(segments):
            E = (invert_transform(relative_transform(est.poses[first], est.poses[last]))
                 @ relative_transform(ref.poses[first], ref.poses[last]))
            t_err[k] = np.linalg.norm(E[:3, 3]) / length
            r_err[k] = rotation_angle_rad(E[:3, :3]) / length
        details = {'n_segments': len(segments), 'lengths_m': self.lengths_m,
                   'path_length_m': float(ref.distances_m[-1])}
        t_pct = t_err * 100.0
        r_deg_100m = np.degrees(r_err) * 100.0
        return (MetricResult('kitti_t_rel', '%', t_pct, ErrorStatistics.of(t_pct), details),
                MetricResult('kitti_r_rel', 'deg/100m', r_deg_100m,
                             ErrorStatistics.of(r_deg_100m), details))
