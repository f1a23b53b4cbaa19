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

from glob import glob

from setuptools import find_packages, setup

PACKAGE = 'brightvo_ros'

setup(
    name=PACKAGE,
    version='0.1.0',
    packages=find_packages(include=['brightvo_core', 'brightvo_core.*',
                                    'brightvo_ros', 'brightvo_ros.*']),
    # the demo checkpoint the network front end loads when none is configured
    package_data={'brightvo_core.vonet': ['demo/*.safetensors', 'demo/*.md']},
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + PACKAGE]),
        ('share/' + PACKAGE, ['package.xml']),
        ('share/' + PACKAGE + '/launch', glob('launch/*.launch.py')),
        ('share/' + PACKAGE + '/config', glob('config/*.yaml')),
    ],
    # Versions are pinned in requirements.txt; these are the minimum the code needs.
    install_requires=['setuptools', 'numpy', 'rosbags', 'tqdm', 'pyyaml'],
    zip_safe=True,
    maintainer='brightvo maintainers',
    maintainer_email='brightvo@example.com',
    description='BrightVO visual-inertial odometry for ROS 2 (low light, CPU).',
    license='Apache-2.0',
    python_requires='>=3.10',
    entry_points={
        'console_scripts': [
            'vo_node = brightvo_ros.vo_node:console_main',
            'brightvo_play = brightvo_ros.play:main',
            'brightvo = brightvo_core.cli:main',
        ],
    },
)
