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
ROS message <-> core types for the node.

Decoding is brightvo_core.datasets.messages' (it reads attributes, so rclpy messages and the
rosbags classes used in the tests behave the same); encoding builds rclpy messages through the
same MessageEncoder, given a message-class lookup.
"""

import functools
import importlib

from brightvo_core.datasets.messages import (
    camera_info_from_msg,
    compressed_image_from_msg,
    image_from_msg,
    imu_from_msg,
    MessageEncoder,
    stamp_to_ns,
)
from brightvo_core.types import StampedTransform

__all__ = ['camera_info_from_msg', 'compressed_image_from_msg', 'image_from_msg',
           'imu_from_msg', 'message_class', 'rclpy_encoder', 'stamp_to_ns',
           'transform_stamped']


@functools.cache
def message_class(msgtype):
    """
    Return the rclpy class of 'pkg/msg/Name' (or 'pkg/Name').

    rosidl_runtime_py's get_message does this on a ROS install; it is not among the Jazzy
    wheels on PyPI, and the generated modules are all it needs.
    """
    parts = msgtype.split('/')
    if len(parts) == 2:
        parts.insert(1, 'msg')
    if len(parts) != 3 or not all(parts):
        raise ValueError(f'not a ROS message type name: {msgtype!r}')
    package, kind, name = parts
    try:
        return getattr(importlib.import_module(f'{package}.{kind}'), name)
    except (ImportError, AttributeError) as err:
        raise ValueError(f'message type {msgtype} is not installed ({err})') from err


def rclpy_encoder():
    """Return a MessageEncoder that builds rclpy message objects."""
    return MessageEncoder(message_class)


def transform_stamped(encoder, state, odom_frame, base_frame):
    """Build the odom -> base_link TransformStamped of an estimate (its odom pose)."""
    return encoder.transform_stamped(StampedTransform(state.t_ns, odom_frame, base_frame,
                                                      state.T_odom_body))
