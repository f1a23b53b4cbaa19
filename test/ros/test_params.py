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

"""Node parameters: names shared with the core config, checked without ROS where possible."""

import dataclasses
import importlib.util
from pathlib import Path

from brightvo_core.config import config_from_dict, load_config, NODE_ONLY_PARAMETERS
import pytest


def test_node_only_parameters_are_the_node_options():
    if importlib.util.find_spec('rcl_interfaces') is None:
        pytest.skip('rcl_interfaces (ROS 2) is not installed: brightvo_ros.params needs it')
    from brightvo_ros.params import NODE_DESCRIPTIONS, NodeOptions

    names = {f.name for f in dataclasses.fields(NodeOptions)}
    assert names == set(NODE_DESCRIPTIONS)
    assert names | {'use_sim_time'} == set(NODE_ONLY_PARAMETERS)


def test_shared_parameter_file_loads_outside_the_node():
    root = Path(__file__).resolve().parents[2]
    config = load_config(root / 'config' / 'sim.yaml')  # it sets image_transport (node only)
    assert config.topics.right_image == '/camera/right/image_raw'
    assert config_from_dict({'publish_tf': False, 'topics.imu': '/x'}).topics.imu == '/x'
