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
Replay a bag into vo_node on simulated time: vo.launch.py plus `ros2 bag play --clock BAG`.

    ros2 launch brightvo_ros replay.launch.py bag:=bags/sim_day.mcap image_transport:=compressed
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, ExecuteProcess, IncludeLaunchDescription
from launch.launch_description_sources import PythonLaunchDescriptionSource
from launch.substitutions import LaunchConfiguration


def generate_launch_description():
    share = get_package_share_directory('brightvo_ros')
    vo = IncludeLaunchDescription(
        PythonLaunchDescriptionSource(os.path.join(share, 'launch', 'vo.launch.py')),
        launch_arguments={'use_sim_time': 'true',
                          'params': LaunchConfiguration('params')}.items())
    play = ExecuteProcess(cmd=['ros2', 'bag', 'play', '--clock', '100', '--rate',
                               LaunchConfiguration('rate'), LaunchConfiguration('bag')],
                          output='screen')
    return LaunchDescription([
        DeclareLaunchArgument('bag', description='the bag to replay (.mcap, .db3, folder)'),
        DeclareLaunchArgument('rate', default_value='1.0', description='playback rate'),
        DeclareLaunchArgument('params', default_value=os.path.join(share, 'config',
                                                                   'sim.yaml')),
        vo, play])
