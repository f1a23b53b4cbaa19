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
The node's parameters, declared once each and validated at start.

Every core config field (dotted names, read-only: a change needs a restart), plus a few that
only the node has. An invalid value stops the node with a clear message.
"""

from dataclasses import dataclass

from brightvo_core.config import BrightVOConfig, config_from_dict, flatten_config
from brightvo_core.frontends import DEFAULT_FRONTEND, FRONTENDS
from rcl_interfaces.msg import ParameterDescriptor


@dataclass(frozen=True)
class NodeOptions:
    """What the node itself needs beyond the core config."""

    image_transport: str = 'raw'
    publish_tf: bool = True
    frontend: str = DEFAULT_FRONTEND
    path_max_length: int = 2000
    extrinsics_from_tf: bool = True
    tf_timeout_s: float = 2.0
    diagnostics_period_s: float = 1.0
    camera_info_timeout_s: float = 5.0
    # fx, fy, cx, cy, width, height; all zero: take them from camera_info
    camera_intrinsics: tuple = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    stereo: bool = True


NODE_DESCRIPTIONS = {
    'image_transport': 'raw (sensor_msgs/Image on "image") or compressed '
                       '(sensor_msgs/CompressedImage on "image/compressed")',
    'publish_tf': 'broadcast odom_frame -> base_frame (false when robot_localization fuses us)',
    'frontend': 'front end: tracks (the default: feature tracks as landmarks in the '
                'smoother), geometric (classical pairwise), both stereo when a right camera '
                'exists; brightvo (the network; network.* parameters) or hybrid (tracks and '
                'the network, each pose its own factor)',
    'path_max_length': 'poses kept in the published nav_msgs/Path',
    'extrinsics_from_tf': 'look up base_frame -> camera / IMU frames in TF once at start; '
                          'false: use the extrinsics.* parameters',
    'tf_timeout_s': 'how long to wait for those transforms before using the parameters',
    'diagnostics_period_s': 'period of the /diagnostics message',
    'camera_info_timeout_s': 'warn when no camera_info arrived for this long',
    'camera_intrinsics': '[fx, fy, cx, cy, width, height] of the rectified image, for cameras '
                         'without camera_info; all zero: use camera_info',
    'stereo': 'pair "image" with "right/image" (rectified; baseline from right/camera_info) for '
              'metric motion; false, or no right camera_info at the first image: monocular',
}


def _ros_value(value):
    return list(value) if isinstance(value, tuple) else value


def declare_parameters(node):
    """
    Declare every parameter once, with a description, from the core defaults.

    Dynamically typed, so that rclpy takes ``1`` for a float and a wrong type reaches our
    validation, which names the parameter and what it expects (rclpy's own check ends in a
    traceback and refuses ``1`` for ``1.0``).
    """
    for name, value in flatten_config(BrightVOConfig()).items():
        node.declare_parameter(name, _ros_value(value), ParameterDescriptor(
            description=f'brightvo_core.config {name} (default {value!r})', read_only=True,
            dynamic_typing=True))
    for name, description in NODE_DESCRIPTIONS.items():
        node.declare_parameter(name, _ros_value(getattr(NodeOptions(), name)),
                               ParameterDescriptor(description=description, read_only=True,
                                                   dynamic_typing=True))


def _plain(value):
    # rclpy gives arrays as array.array or list: the core config wants lists of numbers
    return list(value) if hasattr(value, '__len__') and not isinstance(value, str) else value


def read_parameters(node):
    """Return (BrightVOConfig, NodeOptions); raises ConfigError naming a bad parameter."""
    from brightvo_core.errors import ConfigError

    values = {name: _plain(node.get_parameter(name).value)
              for name in flatten_config(BrightVOConfig())}
    config = config_from_dict(values)
    options = NodeOptions(**{name: _node_value(name, node.get_parameter(name).value)
                             for name in NODE_DESCRIPTIONS})
    if options.image_transport not in ('raw', 'compressed'):
        raise ConfigError(f'image_transport: {options.image_transport!r} not in (raw, '
                          'compressed)')
    if options.frontend not in FRONTENDS:
        raise ConfigError(f'frontend: {options.frontend!r} is not one of '
                          f'({", ".join(FRONTENDS)})')
    if options.path_max_length < 1 or options.tf_timeout_s < 0:
        raise ConfigError('path_max_length must be >= 1 and tf_timeout_s >= 0')
    if len(options.camera_intrinsics) != 6:
        raise ConfigError('camera_intrinsics: expected [fx, fy, cx, cy, width, height]')
    return config, options


def intrinsics_parameter(options, frame_id='camera'):
    """Return the intrinsics from the camera_intrinsics parameter, or None when unset."""
    from brightvo_core.types import CameraIntrinsics

    fx, fy, cx, cy, width, height = options.camera_intrinsics
    if fx <= 0:
        return None
    return CameraIntrinsics(int(width), int(height), fx, fy, cx, cy, frame_id=frame_id)


def _node_value(name, value):
    """Return a node option's value as its default's type (an int is fine for a float)."""
    from brightvo_core.errors import ConfigError

    default = getattr(NodeOptions(), name)
    if isinstance(default, tuple):
        if not hasattr(value, '__len__') or isinstance(value, str) or not all(
                _is_number(v) for v in value):
            raise ConfigError(f'{name}: expected a list of numbers, got {value!r}')
        return tuple(float(v) for v in value)
    if isinstance(default, float) and _is_number(value):
        return float(value)
    if type(value) is not type(default):
        raise ConfigError(f'{name}: expected {type(default).__name__}, got {value!r}')
    return value


def _is_number(value):
    return isinstance(value, (int, float)) and not isinstance(value, bool)
