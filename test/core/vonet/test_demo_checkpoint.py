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

"""The demo checkpoint in the package: it loads by default, is small, calibrated, and helps."""

import json
from pathlib import Path

from brightvo_core.cli import main
from brightvo_core.config import NetworkConfig
from brightvo_core.frontends.network import demo_checkpoint, load_network_frontend
from brightvo_core.vonet.checkpoint import load_checkpoint
import pytest
import torch

BAG = Path(__file__).resolve().parents[3] / 'bags' / 'sim_day.mcap'


def test_the_demo_checkpoint_ships_small_and_calibrated():
    path = demo_checkpoint()
    assert path.is_file(), 'the package must carry the demo checkpoint'
    assert path.stat().st_size <= 25 * 2 ** 20
    model, config, info = load_checkpoint(path)
    assert (config.size, config.fusion) == ('tiny', 'early')
    # trained on simulator drives of every condition, calibrated on other drives
    trained_on = ' '.join(info['train'])
    assert all(c in trained_on for c in ('day', 'dusk', 'night', 'midnight', 'rain'))
    assert info['calibration']['window_pairs'] == 20
    assert not set(info['calibration']['val']) & set(info['train'] + info['val'])
    assert not torch.allclose(model.variance_scale, torch.ones(6))


def test_the_network_front_end_loads_it_when_no_checkpoint_is_configured():
    frontend = load_network_frontend(NetworkConfig())
    assert frontend.name == 'brightvo' and frontend.metric


def test_fused_with_the_imu_it_beats_the_imu_alone_on_the_sample_bag(tmp_path):
    # what the README demo promises: a meaningful trajectory, not noise
    if not BAG.is_file():
        pytest.skip(f'{BAG} is not in this checkout')
    assert main(['run', str(BAG), '--frontend', 'brightvo', '--out', str(tmp_path)]) == 0
    metrics = json.loads((tmp_path / 'metrics.json').read_text())
    assert metrics['frontend'] == 'brightvo'
    assert metrics['fused']['ate_rmse_m'] < 0.9 * metrics['imu_only']['ate_rmse_m']
