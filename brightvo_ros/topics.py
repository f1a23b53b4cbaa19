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
The node's topic names, relative, and how a launch file remaps them: one table for both.

Each row: (the node's name, the launch argument that sets it, a suffix). A topic that hangs
off another (``image/compressed``, ``odom/imu_rate``) follows its argument, so remapping
``odom`` to ``/brightvo/odom`` moves ``odom/imu_rate`` to ``/brightvo/odom/imu_rate``.
"""

REMAPPABLE = (
    ('image', 'image', ''),
    ('image/compressed', 'image', '/compressed'),
    ('camera_info', 'camera_info', ''),
    ('right/image', 'right_image', ''),
    ('right/image/compressed', 'right_image', '/compressed'),
    ('right/camera_info', 'right_camera_info', ''),
    ('imu', 'imu', ''),
    ('gnss', 'gnss', ''),
    ('odom', 'odom', ''),
    ('odom/imu_rate', 'odom', '/imu_rate'),
    ('path', 'path', ''),
)


def remappings(targets):
    """Return (node name, topic) pairs for the launch arguments given in ``targets``."""
    return [(name, targets[argument] + suffix) for name, argument, suffix in REMAPPABLE
            if argument in targets]
