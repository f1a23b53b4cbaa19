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
The node as users run it: ``vo_node`` in its own process, ``brightvo_play`` in another.

Each test gets its own ROS domain on loopback, so tests (and other sessions) never hear each
other. The test process holds a ``Collector`` node that records what vo_node publishes.
"""

import os
from pathlib import Path
import signal
import subprocess
import sys
import threading
import time

from brightvo_ros.topics import remappings

ROOT = Path(__file__).resolve().parents[2]
BIN = Path(sys.executable).parent
# the sample bags' topics, remapped as vo.launch.py does
SIM_REMAPS = dict(remappings({
    'image': '/camera/image_raw', 'camera_info': '/camera/camera_info',
    'right_image': '/camera/right/image_raw', 'right_camera_info': '/camera/right/camera_info',
    'imu': '/imu/data'}))
LEFT_IMAGE_TOPICS = ('/camera/image_raw', '/camera/image_raw/compressed')
_NEXT_DOMAIN = [1 + os.getpid() % 90]


def new_domain():
    """Return a ROS domain id of this test process's own (1..100)."""
    _NEXT_DOMAIN[0] = 1 + _NEXT_DOMAIN[0] % 100
    return _NEXT_DOMAIN[0]


def ros_env(domain):
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
               PYTHONUNBUFFERED='1')
    env.pop('ROS_LOCALHOST_ONLY', None)  # deprecated in Jazzy; the range above replaces it
    return env


def ros_value(value):
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, (list, tuple)):
        return '[' + ','.join(ros_value(v) for v in value) + ']'
    return str(value)


class NodeProcess:
    """vo_node started by its console script; stop() ends it by a signal."""

    def __init__(self, domain, params=None, params_file=None, remaps=SIM_REMAPS):
        args = [str(BIN / 'vo_node'), '--ros-args']
        if params_file:
            args += ['--params-file', str(params_file)]
        for name, value in (params or {}).items():
            args += ['-p', f'{name}:={ros_value(value)}']
        for name, target in remaps.items():
            args += ['-r', f'{name}:={target}']
        self.started = time.monotonic()
        self.process = subprocess.Popen(args, env=ros_env(domain), stdout=subprocess.PIPE,
                                        stderr=subprocess.STDOUT, text=True)
        self.output = []
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self):
        for line in self.process.stdout:
            self.output.append(line.rstrip('\n'))

    @property
    def text(self):
        return '\n'.join(self.output)

    def wait(self, timeout_s):
        """Wait for the process to exit on its own; returns its exit code."""
        code = self.process.wait(timeout_s)
        self._reader.join(2.0)
        return code

    def stop(self, sig=signal.SIGINT, timeout_s=10.0):
        """Send ``sig``; returns (exit code, seconds until it exited)."""
        if self.process.poll() is not None:
            return self.process.returncode, 0.0
        sent = time.monotonic()
        self.process.send_signal(sig)
        try:
            code = self.process.wait(timeout_s)
        except subprocess.TimeoutExpired:
            self.process.kill()
            code = self.process.wait()
        self._reader.join(2.0)
        return code, time.monotonic() - sent


def play(domain, bag, *options, timeout_s=600.0):
    """
    Replay a bag by the brightvo_play script (its own process); returns its output.

    The timeout is generous: a paced replay lasts as long as the node takes (a slow machine).
    """
    args = [str(BIN / 'brightvo_play'), str(bag), *options]
    done = subprocess.run(args, env=ros_env(domain), capture_output=True, text=True,
                          timeout=timeout_s)
    assert done.returncode == 0, done.stdout + done.stderr
    return done.stdout + done.stderr


class Collector:
    """An rclpy node in the test process (its own context) recording vo_node's output."""

    def __init__(self, domain, paths=True):
        """Join ``domain``; ``paths``: record /path too (each message holds the whole path)."""
        import rclpy
        from rclpy.executors import SingleThreadedExecutor

        self.rclpy = rclpy
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain)
        self.node = rclpy.create_node('collector', context=self.context)
        self.odometry, self.paths, self.diagnostics = [], [], {}
        self._subscribe(paths)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _subscribe(self, paths):
        from diagnostic_msgs.msg import DiagnosticArray
        from nav_msgs.msg import Odometry
        from nav_msgs.msg import Path as PathMsg

        self.node.create_subscription(Odometry, '/odom', self.odometry.append, 1000)
        if paths:
            self.node.create_subscription(PathMsg, '/path', self.paths.append, 10)
        self.node.create_subscription(DiagnosticArray, '/diagnostics', self._on_diagnostics,
                                      10)

    def _spin(self):
        from rclpy.executors import ExternalShutdownException

        try:
            self.executor.spin()
        except ExternalShutdownException:
            pass

    def _on_diagnostics(self, msg):
        for status in msg.status:
            if status.name == 'brightvo: vo_node':
                self.diagnostics = {v.key: v.value for v in status.values}
                self.diagnostics['_message'] = status.message

    def wait_for(self, predicate, timeout_s):
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if predicate():
                return True
            time.sleep(0.05)
        return predicate()

    def clear(self):
        """Forget what was recorded (before the next node process starts)."""
        self.odometry.clear()
        self.paths.clear()
        self.diagnostics = {}

    def wait_ready(self, timeout_s=60.0):
        """Wait for vo_node's first diagnostics (it has started and is subscribed)."""
        assert self.wait_for(lambda: bool(self.diagnostics), timeout_s), 'vo_node never came up'

    def call_reset(self, timeout_s=5.0):
        from std_srvs.srv import Trigger

        client = self.node.create_client(Trigger, '/vo_node/reset')
        assert client.wait_for_service(timeout_sec=timeout_s)
        future = client.call_async(Trigger.Request())
        assert self.wait_for(future.done, timeout_s)
        return future.result()

    def close(self):
        self.executor.shutdown(timeout_sec=2.0)
        self.node.destroy_node()
        self.rclpy.try_shutdown(context=self.context)
        self._thread.join(2.0)


def image_stamps(bag, duration_s=0.0, topic=None):
    """Log times of a bag's left images (the first ``duration_s`` seconds, 0: all)."""
    from brightvo_core.datasets.rosbag import BagReader

    with BagReader(bag) as reader:
        end = reader.start_time_ns + duration_s * 1e9 if duration_s else None
        topic = topic or next(t for t in LEFT_IMAGE_TOPICS if t in reader.topics)
        return [log_t for _, _, log_t, _ in reader.raw_messages([topic])
                if end is None or log_t <= end]


def stamp_ns(stamp):
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def odometry_trajectory(messages):
    """Return the published odometry as a Trajectory (odom poses, stamped)."""
    from brightvo_core.evaluation.trajectory import Trajectory
    from brightvo_core.geometry import make_transform, rotation_from_quat_xyzw
    import numpy as np

    poses = []
    for m in messages:
        p, q = m.pose.pose.position, m.pose.pose.orientation
        poses.append(make_transform(rotation_from_quat_xyzw([q.x, q.y, q.z, q.w]),
                                    [p.x, p.y, p.z]))
    return Trajectory(np.stack(poses), [stamp_ns(m.header.stamp) for m in messages])
