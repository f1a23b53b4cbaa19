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
Start vo_node with a parameter file and the topic remappings of a camera + IMU driver.

    ros2 launch brightvo_ros vo.launch.py params:=my_robot.yaml \
        image:=/camera/image_raw camera_info:=/camera/camera_info imu:=/imu/data

(params defaults to the package's config/sim.yaml.)
"""

import os

from ament_index_python.packages import get_package_share_directory
from brightvo_ros.topics import REMAPPABLE
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node


def generate_launch_description():
    share = get_package_share_directory('brightvo_ros')
    arguments = {
        'params': (os.path.join(share, 'config', 'sim.yaml'), 'parameter YAML file'),
        'use_sim_time': ('false', 'use /clock (true when replaying a bag with --clock)'),
        'image': ('/camera/image_raw', 'image topic (its /compressed twin with '
                                       'image_transport compressed)'),
        'camera_info': ('/camera/camera_info', 'camera_info topic'),
        'right_image': ('/camera/right/image_raw', 'right image of a stereo pair (stereo: true)'),
        'right_camera_info': ('/camera/right/camera_info', 'its camera_info'),
        'imu': ('/imu/data', 'IMU topic'),
        'gnss': ('/gnss/fix', 'NavSatFix topic (optional)'),
        'odom': ('/brightvo/odom', 'published odometry (and odom/imu_rate beside it)'),
        'path': ('/brightvo/path', 'published path'),
    }
    declared = [DeclareLaunchArgument(name, default_value=default, description=text)
                for name, (default, text) in arguments.items()]
    node = Node(
        package='brightvo_ros', executable='vo_node', name='vo_node', output='screen',
        parameters=[LaunchConfiguration('params'),
                    {'use_sim_time': LaunchConfiguration('use_sim_time')}],
        remappings=[(name, [LaunchConfiguration(argument), suffix])
                    for name, argument, suffix in REMAPPABLE])
    return LaunchDescription([*declared, node])
