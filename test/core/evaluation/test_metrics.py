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

from brightvo_core.errors import EvaluationError
from brightvo_core.evaluation.alignment import umeyama
from brightvo_core.evaluation.association import associate
from brightvo_core.evaluation.metrics import (
    AbsoluteTrajectoryError,
    KittiOdometryError,
    pairs_by_distance,
    RelativePoseError,
)
from brightvo_core.evaluation.report import evaluate
from brightvo_core.evaluation.trajectory import Trajectory
from brightvo_core.geometry import make_transform, so3_exp
import numpy as np
import pytest
from trajectory_helpers import drive, wiggly


def test_umeyama_recovers_a_known_similarity():
    rng = np.random.default_rng(1)
    src = rng.normal(size=(100, 3))
    R_true = so3_exp([0.3, -0.2, 1.0])
    dst = 2.5 * src @ R_true.T + [1.0, 2.0, 3.0]
    R, t, s = umeyama(src, dst, with_scale=True)
    np.testing.assert_allclose(R, R_true, atol=1e-10)
    np.testing.assert_allclose(t, [1.0, 2.0, 3.0], atol=1e-10)
    assert s == pytest.approx(2.5)
    assert umeyama(src, dst, with_scale=False)[2] == 1.0


def test_umeyama_aligns_a_straight_line_but_rejects_a_point():
    line = np.outer(np.arange(10.0), [1.0, 0.0, 0.0])
    R, t, _ = umeyama(line, line + [0.0, 2.0, 0.0], with_scale=False)
    np.testing.assert_allclose(line @ R.T + t, line + [0.0, 2.0, 0.0], atol=1e-9)
    with pytest.raises(EvaluationError, match='degenerate'):
        umeyama(np.ones((5, 3)), line[:5], with_scale=False)


def test_ate_is_zero_after_alignment_of_a_rigidly_moved_copy():
    ref = wiggly()
    est = ref.transformed(make_transform(so3_exp([0.1, 0.2, 0.3]), [5, -3, 2]))
    assert AbsoluteTrajectoryError('se3').compute(est, ref).stats.rmse < 1e-9
    assert AbsoluteTrajectoryError('none').compute(est, ref).stats.rmse > 1.0


def test_sim3_alignment_removes_scale_and_se3_does_not():
    ref = wiggly()
    est = ref.transformed(make_transform(so3_exp([0.0, 0.0, 0.5]), [1, 2, 3]), scale=0.5)
    sim3 = AbsoluteTrajectoryError('sim3').compute(est, ref)
    assert sim3.stats.rmse < 1e-9
    assert sim3.details['scale'] == pytest.approx(2.0)
    assert AbsoluteTrajectoryError('se3').compute(est, ref).stats.rmse > 1.0


def test_ate_of_a_constant_offset_without_alignment():
    ref = wiggly()
    est = ref.transformed(make_transform(np.eye(3), [0.3, 0.4, 0.0]))
    stats = AbsoluteTrajectoryError('none').compute(est, ref).stats
    assert stats.rmse == pytest.approx(0.5)
    assert stats.maximum == pytest.approx(0.5)
    assert stats.n == len(ref)


def test_rpe_over_frames_sees_a_per_step_scale_error():
    ref = drive(100, step_m=1.0)
    est = drive(100, step_m=1.1)
    trans, rot = RelativePoseError(1, 'frames').compute(est, ref)
    assert trans.stats.n == 99
    np.testing.assert_allclose(trans.errors, 0.1, atol=1e-12)
    np.testing.assert_allclose(rot.errors, 0.0, atol=1e-6)
    trans5, _ = RelativePoseError(5, 'frames').compute(est, ref)
    np.testing.assert_allclose(trans5.errors, 0.5, atol=1e-12)


def test_rpe_rotation_error_in_degrees():
    ref = drive(50, yaw_per_step=0.0)
    est = drive(50, yaw_per_step=np.radians(2.0))
    _, rot = RelativePoseError(1, 'frames').compute(est, ref)
    np.testing.assert_allclose(rot.errors, 2.0, atol=1e-9)


def test_pairs_by_distance_are_consecutive_stretches():
    positions = np.outer(np.arange(0, 31, 1.0), [1, 0, 0])  # 0..30 m in 1 m steps
    pairs = pairs_by_distance(positions, 10.0)
    assert pairs.tolist() == [[10, 20], [20, 30]]


def devkit_span_ratio(metric, ref):
    # The devkit ends a segment at the first frame *beyond* its length and still divides by
    # the nominal length: a 100 m segment on 1 m steps spans 101 m.
    return np.array([(last - first) / length for first, last, length in metric.segments(ref)])


def test_kitti_metric_of_a_pure_scale_error():
    # 1 % too long steps on a straight line: 1 % of each segment's span, no rotation error.
    ref = drive(1000, step_m=1.0)
    est = drive(1000, step_m=1.01)
    metric = KittiOdometryError()
    t_rel, r_rel = metric.compute(est, ref)
    np.testing.assert_allclose(t_rel.errors, 1.0 * devkit_span_ratio(metric, ref), rtol=1e-9)
    np.testing.assert_allclose(r_rel.errors, 0.0, atol=1e-6)


def test_kitti_metric_of_a_constant_heading_drift():
    # An extra 0.01 deg per metre on a straight path: r_rel = 1 deg / 100 m everywhere.
    ref = drive(900, step_m=1.0)
    est = drive(900, step_m=1.0, yaw_per_step=np.radians(0.01))
    metric = KittiOdometryError()
    _, r_rel = metric.compute(est, ref)
    np.testing.assert_allclose(r_rel.errors, devkit_span_ratio(metric, ref), rtol=1e-6)


def test_kitti_segments_follow_the_devkit_rule():
    ref = drive(251, step_m=1.0)  # 250 m of path
    segments = KittiOdometryError().segments(ref)
    # from frame 0: 100 m ends at the first frame beyond 100 m, i.e. 101; 200 m at 201
    assert (0, 101, 100) in segments and (0, 201, 200) in segments
    assert all(length <= 200 for _, _, length in segments)
    assert {first for first, _, _ in segments} == set(range(0, 150, 10))


def test_association_by_time_with_tolerance_and_one_to_one():
    ref = drive(100, dt_ns=100_000_000)
    est = Trajectory(ref.poses[::2], ref.stamps_ns[::2] + 3_000_000)  # 3 ms late, every other
    est_m, ref_m = associate(est, ref, 5_000_000)
    assert len(est_m) == 50
    np.testing.assert_array_equal(ref_m.stamps_ns, ref.stamps_ns[::2])
    with pytest.raises(EvaluationError, match='no poses match'):
        associate(est, ref, 1_000_000)


def test_association_without_stamps_needs_equal_lengths():
    a = Trajectory(drive(10).poses)
    b = Trajectory(drive(11).poses)
    with pytest.raises(EvaluationError, match='pair by index'):
        associate(a, b, 0)
    with pytest.raises(EvaluationError, match='one trajectory has timestamps'):
        associate(a, drive(10), 0)


def test_evaluate_reports_every_key_and_states_alignment():
    ref = drive(600, step_m=1.0)
    est = drive(600, step_m=1.02)  # straight: relative error is 2 % of every segment
    summary = evaluate(est, ref)
    for key in ('ate_rmse_m', 'rpe_trans_m', 'rpe_rot_deg', 'kitti_t_rel_pct',
                'kitti_r_rel_deg_per_100m', 'n_poses', 'alignment'):
        assert key in summary
    assert summary['alignment'] == 'se3'
    assert summary['kitti_t_rel_pct'] == pytest.approx(2.0, rel=0.05)


def test_evaluate_short_path_has_no_kitti_figures_but_says_why():
    summary = evaluate(drive(20), drive(20))
    assert np.isnan(summary['kitti_t_rel_pct'])
    assert 'shorter than the shortest KITTI segment' in summary['kitti_note']
