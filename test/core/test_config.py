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

from brightvo_core.config import BrightVOConfig, config_from_dict, flatten_config, load_config
from brightvo_core.errors import ConfigError
import pytest


def test_defaults_validate():
    config = BrightVOConfig().validate()
    assert config.evaluation.alignment == 'se3'
    assert config.frames.odom_frame == 'odom'


def test_plain_nested_and_ros_parameter_files_give_the_same_config(tmp_path):
    plain = tmp_path / 'plain.yaml'
    plain.write_text('topics:\n  imu: /my/imu\nevaluation:\n  rpe_delta: 5\n')
    ros = tmp_path / 'ros.yaml'
    ros.write_text('vo_node:\n  ros__parameters:\n    topics.imu: /my/imu\n'
                   '    evaluation.rpe_delta: 5\n')
    a, b = load_config(plain), load_config(ros)
    assert a == b
    assert a.topics.imu == '/my/imu'
    assert a.evaluation.rpe_delta == 5.0  # int accepted for a float field


def test_flatten_lists_every_leaf_with_dotted_names():
    flat = flatten_config(BrightVOConfig())
    assert flat['topics.imu'] == '/imu/data'
    assert flat['evaluation.alignment'] == 'se3'
    assert config_from_dict(flat) == BrightVOConfig()


@pytest.mark.parametrize('values, message', [
    ({'topics': {'imu': 3}}, r'topics\.imu: expected str'),
    ({'topics': {'camera': '/x'}}, r'topics\.camera: unknown parameter'),
    ({'evaluation': {'alignment': 'affine'}}, r'evaluation\.alignment'),
    ({'evaluation': {'rpe_delta': -1}}, r'evaluation\.rpe_delta'),
    ({'frames': {'odom_frame': 'a', 'base_frame': 'a'}}, 'must differ'),
    ({'network': {'mode': 'fp8'}}, r"network\.mode: 'fp8' is not one of fp32"),
    ({'network': {'threads': 0}}, r'network\.threads: 0'),
    ({'backend': {'keyframe_min_interval_s': 0.5}}, r'backend\.keyframe_min_interval_s: must be'),
    ({'topics': 'x'}, 'expected a mapping'),
])
def test_invalid_values_name_the_parameter(values, message):
    with pytest.raises(ConfigError, match=message):
        config_from_dict(values)


def test_file_errors_name_the_file(tmp_path):
    bad = tmp_path / 'bad.yaml'
    bad.write_text('topics: [unclosed\n')
    with pytest.raises(ConfigError, match='bad.yaml: not valid YAML'):
        load_config(bad)
    with pytest.raises(ConfigError, match='not found'):
        load_config(tmp_path / 'missing.yaml')
    wrong = tmp_path / 'wrong.yaml'
    wrong.write_text('frames:\n  odom_frame: 1\n')
    with pytest.raises(ConfigError, match=r'wrong.yaml: frames\.odom_frame'):
        load_config(wrong)


def test_shipped_config_files_load():
    from pathlib import Path

    root = Path(__file__).resolve().parents[2]
    files = sorted((root / 'config').glob('*.yaml'))
    assert files, 'config/ ships dataset parameter files'
    for path in files:
        load_config(path)
