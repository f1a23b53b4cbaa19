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

"""One evaluation of an estimate against a reference: the numbers ``brightvo evaluate`` prints."""

import math

from brightvo_core.config import EvaluationConfig
from brightvo_core.evaluation.association import associate
from brightvo_core.evaluation.metrics import (
    AbsoluteTrajectoryError,
    KittiOdometryError,
    RelativePoseError,
)


def evaluate(est, ref, config=None):
    """
    Associate, then compute ATE, RPE and the KITTI metrics; returns a flat JSON-ready dict.

    KITTI figures are NaN (with a note) when the path is shorter than the shortest segment.
    """
    config = config or EvaluationConfig()
    est_m, ref_m = associate(est, ref, round(config.max_time_difference_s * 1e9))
    ate = AbsoluteTrajectoryError(config.alignment).compute(est_m, ref_m)
    rpe_delta = int(config.rpe_delta) if config.rpe_unit == 'frames' else config.rpe_delta
    rpe_t, rpe_r = RelativePoseError(rpe_delta, config.rpe_unit).compute(est_m, ref_m)
    kitti = KittiOdometryError()
    summary = {
        'n_poses': len(est_m),
        'n_poses_estimate': len(est),
        'n_poses_reference': len(ref),
        'alignment': config.alignment,
        'alignment_scale': ate.details['scale'],
        'ate_rmse_m': ate.stats.rmse,
        'ate_mean_m': ate.stats.mean,
        'ate_median_m': ate.stats.median,
        'ate_max_m': ate.stats.maximum,
        'rpe_delta': rpe_delta,
        'rpe_unit': config.rpe_unit,
        'rpe_pairs': rpe_t.stats.n,
        'rpe_trans_m': rpe_t.stats.rmse,
        'rpe_trans_mean_m': rpe_t.stats.mean,
        'rpe_rot_deg': rpe_r.stats.rmse,
        'rpe_rot_mean_deg': rpe_r.stats.mean,
        'path_length_m': float(ref_m.distances_m[-1]),
    }
    t_rel, r_rel = kitti.compute(est_m, ref_m)
    summary.update(kitti_t_rel_pct=t_rel.stats.mean, kitti_r_rel_deg_per_100m=r_rel.stats.mean,
                   kitti_segments=t_rel.stats.n)
    if summary['kitti_segments'] == 0:
        summary['kitti_note'] = (f'path of {summary["path_length_m"]:.1f} m is shorter than '
                                 f'the shortest KITTI segment ({kitti.lengths_m[0]} m)')
    return summary


def format_table(summary):
    """Format an evaluate() summary as a table that states alignment and RPE delta."""
    scale = (f', scale {summary["alignment_scale"]:.4f}'
             if summary['alignment'] == 'sim3' else '')
    rpe = f'RPE over {summary["rpe_delta"]} {summary["rpe_unit"]}'
    rows = [
        ('poses matched', f'{summary["n_poses"]} (estimate {summary["n_poses_estimate"]}, '
                          f'reference {summary["n_poses_reference"]})'),
        ('path length', f'{summary["path_length_m"]:.2f} m'),
        (f'ATE RMSE ({summary["alignment"]} alignment{scale})',
         f'{summary["ate_rmse_m"]:.4f} m'),
        ('ATE mean / median / max',
         f'{summary["ate_mean_m"]:.4f} / {summary["ate_median_m"]:.4f} / '
         f'{summary["ate_max_m"]:.4f} m'),
        (f'{rpe}, translation RMSE', f'{summary["rpe_trans_m"]:.4f} m'),
        (f'{rpe}, rotation RMSE', f'{summary["rpe_rot_deg"]:.4f} deg'),
        ('KITTI t_rel', _maybe(summary['kitti_t_rel_pct'], '%')),
        ('KITTI r_rel', _maybe(summary['kitti_r_rel_deg_per_100m'], 'deg/100 m')),
    ]
    width = max(len(name) for name, _ in rows)
    lines = [f'{name:<{width}}  {value}' for name, value in rows]
    if 'kitti_note' in summary:
        lines.append(f'note: {summary["kitti_note"]}')
    return '\n'.join(lines)


def _maybe(value, unit):
    return 'n/a' if math.isnan(value) else f'{value:.4f} {unit}'
