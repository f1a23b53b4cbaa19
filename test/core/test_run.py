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

"""`brightvo run` end to end on a real simulated bag: every output file, and the failures."""

import json

from brightvo_core.cli import main
from brightvo_core.datasets.rosbag import BagReader, BagWriter
from brightvo_core.datasets.simulator.sequence import simulate, SimulationSpec
from brightvo_core.evaluation.trajectory import read_kitti, read_tum
from brightvo_core.types import ImuSample, OdometrySample
import numpy as np
import pytest


@pytest.fixture(scope='module')
def bag(tmp_path_factory):
    out = tmp_path_factory.mktemp('bags') / 'day'
    simulate(SimulationSpec('day', duration_s=8.0, seed=3, scale=0.4, compress=True), out)
    return out / 'sim.mcap'


@pytest.fixture(scope='module')
def run_dir(bag, tmp_path_factory):
    out = tmp_path_factory.mktemp('runs') / 'day'
    assert main(['run', str(bag), '--out', str(out)]) == 0
    return out


def test_run_writes_every_output(run_dir, capsys):
    for name in ('trajectory.tum', 'trajectory.kitti', 'trajectory.times', 'odometry.tum',
                 'odometry.mcap', 'metrics.json', 'timing.json', 'trajectory.png'):
        assert (run_dir / name).stat().st_size > 0, name
    tum = read_tum(run_dir / 'trajectory.tum')
    kitti = read_kitti(run_dir / 'trajectory.kitti', run_dir / 'trajectory.times')
    assert len(tum) == len(kitti) >= 70
    np.testing.assert_array_equal(tum.stamps_ns, kitti.stamps_ns)


def test_metrics_cover_fused_and_comparison_runs(run_dir):
    metrics = json.loads((run_dir / 'metrics.json').read_text())
    fused = metrics['fused']
    for key in ('ate_rmse_m', 'rpe_trans_m', 'rpe_rot_deg', 'kitti_t_rel_pct', 'n_poses',
                'alignment'):
        assert key in fused
    assert fused['ate_rmse_m'] < 1.0  # 8 s of stereo + IMU on a day sequence
    # the published covariance against the errors: NEES of the odometry, per pose
    odom = metrics['fused_odom']
    assert odom['nees_poses'] == odom['n_poses'] and odom['nees_position_mean'] > 0
    assert 0 <= odom['nees_position_in_95pct'] <= 1 and odom['nees_yaw_mean'] > 0
    assert metrics['imu_only']['ate_rmse_m'] > fused['ate_rmse_m']
    assert 'ate_vo_only_over_fused' in metrics['ratios']
    timing = json.loads((run_dir / 'timing.json').read_text())
    assert timing['frames_per_s'] > 0 and timing['peak_rss_mb'] > 0
    assert {'frontend', 'smoother'} <= set(timing['stages'])
    assert timing['stages']['smoother']['p90_ms'] >= timing['stages']['smoother']['median_ms']
    # GTSAM's update is one part of the smoother stage, timed apart (once per keyframe and at
    # the start)
    update, stage = timing['stages']['isam2 update'], timing['stages']['smoother']
    assert update['n'] >= stage['n'] and update['median_ms'] < stage['median_ms']
    # and so are the two largest parts of the Python around it, once per keyframe each
    for part in ('landmarks', 'read back'):
        timed = timing['stages'][part]
        assert timed['n'] == stage['n'] and timed['median_ms'] < stage['median_ms'], part


def test_odometry_bag_has_odometry_path_and_tf_static(run_dir, bag):
    with BagReader(run_dir / 'odometry.mcap') as out:
        topics = out.topics
        odometry = [m.value for m in out.messages(['/brightvo/odom'])]
    assert topics['/brightvo/path'][1] == 1
    assert topics['/tf_static'][1] == 1
    assert len(odometry) == len(read_tum(run_dir / 'trajectory.tum'))
    assert all(isinstance(o, OdometrySample) for o in odometry)
    assert odometry[0].frame_id == 'odom' and odometry[0].child_frame_id == 'base_link'


def test_network_front_end_runs_from_a_checkpoint(bag, tmp_path):
    from brightvo_core.vonet.checkpoint import save_checkpoint
    from brightvo_core.vonet.config import ModelConfig
    from brightvo_core.vonet.model import BrightVONet
    import torch

    torch.manual_seed(0)
    model = BrightVONet(ModelConfig(size='tiny', image_height=32, image_width=96))
    # an untrained network that predicts the mean motion (1 m forward, wide variance)
    model.set_target_statistics([0, 0, 1.0, 0, 0, 0], [0.5, 0.5, 0.5, 0.01, 0.01, 0.01])
    save_checkpoint(tmp_path / 'net.safetensors', model)
    out = tmp_path / 'run'
    assert main(['run', str(bag), '--frontend', 'brightvo', '--checkpoint',
                 str(tmp_path / 'net.safetensors'), '--out', str(out)]) == 0
    metrics = json.loads((out / 'metrics.json').read_text())
    assert metrics['frontend'] == 'brightvo'
    assert np.isfinite(metrics['fused']['ate_rmse_m']) and 'ate_rmse_m' in metrics['vo_only']
    assert len(read_tum(out / 'trajectory.tum')) >= 70


def test_missing_checkpoint_is_a_clear_error(bag, tmp_path, capsys):
    assert main(['run', str(bag), '--frontend', 'brightvo', '--checkpoint',
                 str(tmp_path / 'none.safetensors'), '--out', str(tmp_path)]) == 2
    assert 'none.safetensors: no such checkpoint' in capsys.readouterr().err


def test_bag_without_camera_is_a_clear_error(tmp_path, capsys):
    path = tmp_path / 'imu_only.mcap'
    with BagWriter(path) as bag:
        for i in range(10):
            bag.write('/imu/data', i + 1, bag.encoder.imu(ImuSample(i + 1, [0, 0, 0],
                                                                    [0, 0, 9.81])))
    assert main(['run', str(path), '--out', str(tmp_path / 'out')]) == 2
    assert 'no /camera/camera_info' in capsys.readouterr().err


def test_run_on_a_recording_cut_short(bag, tmp_path, capsys, caplog):
    # a recorder killed mid-write: no summary, a chunk cut in half
    cut = tmp_path / 'cut.mcap'
    cut.write_bytes(bag.read_bytes()[: bag.stat().st_size // 2])
    with caplog.at_level('WARNING'):
        assert main(['run', str(cut), '--out', str(tmp_path / 'run'), '--no-compare']) == 0
    warnings = [r.message for r in caplog.records if 'cut short' in r.message]
    assert len(warnings) == 1, warnings
    metrics = json.loads((tmp_path / 'run' / 'metrics.json').read_text())
    assert 30 <= metrics['frames'] <= 45  # about half of the 80 frames
