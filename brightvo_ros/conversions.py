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
same MessageEncoder, given rosidl's message-class lookup.
"""

from brightvo_core.datasets.messages import (
    camera_info_from_msg,
    compressed_image_from_msg,
    image_from_msg,
    imu_from_msg,
    MessageEncoder,
    stamp_to_ns,
)

__all__ = ['camera_info_from_msg', 'compressed_image_from_msg', 'image_from_msg',
           'imu_from_msg', 'rclpy_encoder', 'stamp_to_ns', 'transform_stamped']


def rclpy_encoder():
    """Return a MessageEncoder that builds rclpy message objects."""
    from rosidl_runtime_py.utilities import get_message

    return MessageEncoder(get_message)


def transform_stamped(encoder, state, odom_frame, base_frame):
    """Build the odom -> base_link TransformStamped of an estimate (its odom pose)."""
    from brightvo_core.types import StampedTransform

    message = encoder.tf([StampedTransform(state.t_ns, odom_frame, base_frame,
                                           state.T_odom_body)])
    return message.transforms[0]
