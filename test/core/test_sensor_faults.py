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
Real-sensor faults from `brightvo simulate`, each handled, and each shown to matter.

Lens distortion, lost messages, messages out of order. (The IMU's own clock is in
test_sync.py.)
"""

import dataclasses

from brightvo_core import runner
from brightvo_core.cli import main
from brightvo_core.config import load_config
from brightvo_core.datasets.kitti import KittiSequence
from brightvo_core.datasets.simulator.sequence import simulate, SimulationSpec
from brightvo_core.frontends import build_frontend
from conftest import ROOT
import pytest

LENS = (-0.25, 0.06, 0.0005, -0.0003)


@pytest.fixture(scope='module')
def distorted_bag(tmp_path_factory):
    out = tmp_path_factory.mktemp('lens') / 'sim'
    assert main(['simulate', '--duration', '10', '--scale', '0.5', '--seed', '3',
                 '--distortion=' + ','.join(map(str, LENS)), '--compress',
                 '--out', str(out)]) == 0
    return out


def test_distortion_is_written_to_camera_info_and_calib(distorted_bag):
    config = load_config(ROOT / 'config' / 'sim.yaml')
    for topic in (config.topics.camera_info, config.topics.right_camera_info):
        info = runner.camera_intrinsics(distorted_bag / 'sim.mcap', topic)
        assert info.distortion == (*LENS, 0.0) and info.distortion_model == 'plumb_bob'
    sequence = KittiSequence(distorted_bag, '00')
    assert sequence.intrinsics.distortion == (*LENS, 0.0)
    assert sequence.right_intrinsics.distortion == (*LENS, 0.0)


def test_lens_distortion_handled_and_it_matters(distorted_bag):
    bag = distorted_bag / 'sim.mcap'
    config = runner.bag_extrinsics(bag, load_config(ROOT / 'config' / 'sim.yaml'))

    def ate(frontend):
        result = runner.run_pass(bag, config, frontend)
        assert len(result.states) >= 95
        return runner.metrics_against(result.states, result.ground_truth, config)['ate_rmse_m']

    handled = ate(runner.make_frontend('geometric', bag, config))
    # the same bag read as if its lens were a pinhole
    left, right = (dataclasses.replace(runner.camera_intrinsics(bag, topic), distortion=())
                   for topic in (config.topics.camera_info, config.topics.right_camera_info))
    ignored = ate(build_frontend('geometric', left, right))
    # measured (stereo + IMU): 20 s 0.16 m handled / 18 m ignored. Monocular + IMU is
    # IMU-bound today (1.02 / 1.03 m over 10 s): its lens test is the front end's own
    assert handled < 0.3 and handled < 0.3 * ignored, (handled, ignored)


def simulated(tmp_path_factory, name, **faults):
    out = tmp_path_factory.mktemp(name) / 'sim'
    simulate(SimulationSpec('day', 10.0, seed=4, scale=0.25, compress=True, **faults), out)
    return out / 'sim.mcap'


def run_mode(bag, mode='fused', **imu):
    config = runner.bag_extrinsics(bag, load_config(ROOT / 'config' / 'sim.yaml'))
    config = dataclasses.replace(config, imu=dataclasses.replace(config.imu, **imu),
                                 backend=dataclasses.replace(config.backend, mode=mode))
    frontend = None if mode == 'imu' else runner.make_frontend('geometric', bag, config)
    result = runner.run_pass(bag, config, frontend)
    ate = runner.metrics_against(result.states, result.ground_truth, config)['ate_rmse_m']
    return ate, result


@pytest.fixture(scope='module')
def clean_bag(tmp_path_factory):
    return simulated(tmp_path_factory, 'clean')


def test_lost_messages_are_survived(tmp_path_factory, clean_bag):
    lossy = simulated(tmp_path_factory, 'lossy', drop_fraction=0.05)
    clean_ate, _ = run_mode(clean_bag)
    ate, result = run_mode(lossy)
    frames = result.counters['frames']
    assert frames < 100 and len(result.states) >= frames - 1  # every image that came
    assert result.counters.get('resets', 0) == 0
    assert result.counters['imu received'] < 0.97 * 2001  # the IMU lost its share too
    assert ate < 1.5 * clean_ate + 0.05, (ate, clean_ate)


def test_messages_out_of_order_are_sorted_and_that_matters(tmp_path_factory, clean_bag):
    # each message up to 30 ms late: IMU samples (5 ms apart) arrive out of stamp order
    late = simulated(tmp_path_factory, 'late', reorder_ms=30.0)
    clean_ate, _ = run_mode(clean_bag)
    ate, result = run_mode(late)
    assert result.counters['bad messages skipped'] == 0  # a reorder is not a bad message
    assert 'imu older than the reorder window' not in result.counters
    assert ate < 1.2 * clean_ate + 0.02, (ate, clean_ate)
    # the reorder window is the handling: without it the IMU alone is far worse (measured:
    # over these 10 s 0.67 m against 1.18 m; over 20 s 4.4 m against 32 m and a reset)
    sorted_ate, _ = run_mode(late, 'imu')
    unsorted_ate, unsorted = run_mode(late, 'imu', reorder_window_s=0.0)
    assert unsorted.counters['imu older than the reorder window'] > 500
    assert sorted_ate < 0.75 * unsorted_ate, (sorted_ate, unsorted_ate)
