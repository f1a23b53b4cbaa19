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
Each shipped config (config/*.yaml) runs on the output of its converter.

Real layouts where the team has them (../shared/data: KITTI odometry, EuRoC), the simulator's
KiC4R-style output otherwise; a config naming a topic the bag lacks is one clear error.
"""

import json
from pathlib import Path

from brightvo_core.cli import main
from brightvo_core.datasets.simulator.sequence import simulate, SimulationSpec
from brightvo_core.evaluation.trajectory import read_kitti
from conftest import shared_path
import numpy as np
import pytest

CONFIG = Path(__file__).resolve().parents[2] / 'config'


def run(bag, config, out, capsys, extra=()):
    code = main(['run', str(bag), '--config', str(CONFIG / config), '--out', str(out),
                 '--no-compare', *extra])
    printed = capsys.readouterr()
    assert code == 0, printed.out + printed.err
    return json.loads((out / 'metrics.json').read_text())


def test_the_config_list_is_complete():
    assert {p.name for p in CONFIG.glob('*.yaml')} == {'sim.yaml', 'kitti.yaml', 'kic4r.yaml',
                                                       'euroc.yaml'}


def test_sim_config_on_the_sample_bag(tmp_path, capsys):
    metrics = run(CONFIG.parent / 'bags' / 'sim_day.mcap', 'sim.yaml', tmp_path / 'run', capsys)
    assert metrics['frames'] >= 195 and metrics['fused_odom']['ate_rmse_m'] < 1.0


def test_kitti_config_on_converted_kitti_odometry(tmp_path, capsys):
    root = shared_path('kitti_odometry_head', 'dataset')
    bag = tmp_path / 'kitti.mcap'
    assert main(['convert', 'kitti', '--odometry', str(root), '--sequence', '01',
                 '--compress', '--out', str(bag)]) == 0
    metrics = run(bag, 'kitti.yaml', tmp_path / 'run', capsys)
    assert metrics['frontend_in_use'] == 'tracks' and metrics['stereo']
    assert metrics['frames'] == 51  # = images
    # trajectory.kitti in the devkit's convention: camera 0 in the first camera's frame
    ours = read_kitti(tmp_path / 'run' / 'trajectory.kitti').poses
    np.testing.assert_allclose(ours[0], np.eye(4), atol=1e-9)
    assert len(ours) == 51
    code = main(['evaluate', '--est', str(tmp_path / 'run' / 'trajectory.kitti'), '--gt',
                 str(root / 'poses' / '01.txt'), '--align', 'none',
                 '--json'])
    unaligned = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    # measured: 2.89 m RMSE, 5.7 m max over 51.8 m (the stereo scale runs 6-22 % long on
    # this highway stretch); a body-frame file would be tens of metres off
    assert code == 0 and unaligned['n_poses'] == 51 and unaligned['ate_rmse_m'] < 4.0


def test_kic4r_config_on_converted_kic4r_layout(tmp_path, capsys):
    seq = tmp_path / 'kic4r'
    simulate(SimulationSpec('dusk', duration_s=4.0, seed=5, scale=0.25), seq)
    bag = tmp_path / 'kic4r.mcap'
    assert main(['convert', 'kic4r', str(seq), '--out', str(bag), '--compress']) == 0
    metrics = run(bag, 'kic4r.yaml', tmp_path / 'run', capsys)
    assert metrics['frames'] >= 35 and metrics['fused']['ate_rmse_m'] < 1.0
    # imu.txt and times.txt share one clock: every image finds its IMU (imu.txt was written
    # in absolute time, 1 s ahead of times.txt, and the first second went without IMU)
    assert not {k for k in metrics['counters'] if 'without IMU' in k}, metrics['counters']


@pytest.mark.parametrize('camera', ['stereo', 'mono'])
def test_euroc_config_on_converted_euroc(euroc_bag, tmp_path, capsys, camera):
    # the real snippet: a MAV standing, a biased gyro, k1 = -0.28, a pair not rectified
    metrics = run(euroc_bag, 'euroc.yaml', tmp_path / 'run', capsys,
                  ['--mono'] if camera == 'mono' else [])
    assert metrics['frontend_in_use'] == 'tracks'  # the default
    assert metrics['stereo'] == (camera == 'stereo')
    assert metrics['frames'] >= 90  # 95 images
    assert metrics['counters'].get('keyframes without IMU', 0) == 0
    assert metrics['counters'].get('resets', 0) == 0
    # measured: stereo 3 / 8 mm, mono 2 / 5 mm (fused / published odometry)
    assert metrics['fused']['ate_rmse_m'] < 0.02 and metrics['fused_odom']['ate_rmse_m'] < 0.02


def test_a_topic_the_bag_lacks_is_one_clear_error(euroc_bag, tmp_path, capsys):
    capsys.readouterr()
    code = main(['run', str(euroc_bag), '--config', str(CONFIG / 'sim.yaml'), '--out',
                 str(tmp_path / 'run')])
    err = capsys.readouterr().err
    assert code != 0 and 'Traceback' not in err
    assert len(err.strip().splitlines()) == 1, err
    assert '/camera/camera_info' in err and '/cam0/camera_info' in err, err


@pytest.mark.parametrize('name', ['kitti.yaml', 'kic4r.yaml', 'euroc.yaml', 'sim.yaml'])
def test_every_config_loads(name):
    from brightvo_core.config import load_config

    assert load_config(CONFIG / name).imu.max_wait_s > 0


def test_euroc_rectified_from_tf_static_without_rectified_infos(euroc_bag, tmp_path, capsys):
    # a driver's CameraInfos: raw K and D only (R = I, no Tx in the right P); the pair is
    # rectified from both cameras' poses on /tf_static
    import dataclasses

    from brightvo_core.datasets.rosbag import BagReader, BagWriter
    from brightvo_core.types import CameraIntrinsics, ImageFrame, ImuSample

    plain = tmp_path / 'plain.mcap'
    with BagReader(euroc_bag) as bag, BagWriter(plain) as out:
        enc = out.encoder
        for m in bag.messages():
            if isinstance(m.value, CameraIntrinsics):
                raw = dataclasses.replace(m.value, baseline_m=0.0, rectification=(),
                                          projection=())
                out.write(m.topic, m.log_t_ns, enc.camera_info(m.log_t_ns, raw))
            elif isinstance(m.value, ImageFrame):
                out.write(m.topic, m.log_t_ns, enc.image(m.value))
            elif isinstance(m.value, ImuSample):
                out.write(m.topic, m.log_t_ns, enc.imu(m.value))
            elif m.topic == '/tf_static':
                out.write(m.topic, m.log_t_ns, enc.tf(m.value))
            else:
                out.write(m.topic, m.log_t_ns, enc.odometry_sample(m.value))
    metrics = run(plain, 'euroc.yaml', tmp_path / 'run', capsys)
    assert metrics['frontend_in_use'] == 'tracks' and metrics['stereo']
    assert metrics['frames'] >= 90
    assert metrics['fused']['ate_rmse_m'] < 0.02 and metrics['fused_odom']['ate_rmse_m'] < 0.02
