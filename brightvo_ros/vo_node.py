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
Entry point of ``ros2 run brightvo_ros vo_node``.

The node around the VioPipeline is built in the ROS node issue (#4); until the pipeline
exists this entry point says so plainly instead of starting a node that estimates nothing.
"""

import sys


def main(args=None):
    try:
        import rclpy  # noqa: F401 only checks that ROS 2 is sourced
    except ImportError:
        print('vo_node: rclpy is not importable; source a ROS 2 Jazzy install first '
              '(for work without ROS use the `brightvo` command)', file=sys.stderr)
        return 1
    print('vo_node: the odometry node is not available in this release yet: the VioPipeline '
          'it wraps lands first (see the README); use `brightvo` for offline work',
          file=sys.stderr)
    return 1


if __name__ == '__main__':
    sys.exit(main())
