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

(The IMU's own clock is in test_sync.py.)
"""

import dataclasses

from brightvo_core import runner
from brightvo_core.cli import main
from brightvo_core.config import load_config
from brightvo_core.datasets.kitti import KittiSequence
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
