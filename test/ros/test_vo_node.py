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
vo_node under real ROS 2 (Jazzy): skipped, with the reason, where rclpy is not importable.

Starts the node in-process, publishes the sample day bag's stereo camera_info, compressed
images and IMU (raw CDR from the bag, deserialised into rclpy messages) at 4x their rate (the
node goes stereo), and checks the
odometry: it arrives at the image rate with the right frames, finite non-zero covariance,
stamps equal to the image stamps and increasing, TF equal to it; then ~/reset answers.
"""

from pathlib import Path
import threading
import time

import numpy as np
import pytest

rclpy = pytest.importorskip('rclpy', reason='rclpy (ROS 2 Jazzy) is not installed here; '
                                            'this test runs where ROS 2 is sourced')

BAG = Path(__file__).resolve().parents[2] / 'bags' / 'sim_day.mcap'
TOPICS = {'/camera/camera_info': 'camera_info', '/camera/image_raw/compressed':
          'image/compressed', '/camera/right/camera_info': 'right/camera_info',
          '/camera/right/image_raw/compressed': 'right/image/compressed', '/imu/data': 'imu'}


@pytest.fixture
def ros():
    rclpy.init()
    yield
    rclpy.try_shutdown()


def raw_messages(limit_s=8.0):
    from rosbags.rosbag2 import Reader

    with Reader(BAG) as reader:
        connections = [c for c in reader.connections if c.topic in TOPICS]
        start = None
        for connection, t_ns, raw in reader.messages(connections=connections):
            start = t_ns if start is None else start
            if t_ns - start > limit_s * 1e9:
                return
            yield connection.topic, connection.msgtype, t_ns, bytes(raw)


def test_node_publishes_odometry_tf_and_serves_reset(ros):
    from brightvo_ros.vo_node import VoNode
    from rclpy.executors import MultiThreadedExecutor
    from rclpy.parameter import Parameter
    from rclpy.serialization import deserialize_message
    from rosidl_runtime_py.utilities import get_message
    from std_srvs.srv import Trigger
    from tf2_ros import Buffer, TransformListener

    node = VoNode(parameter_overrides=[
        Parameter('image_transport', value='compressed'),
        Parameter('extrinsics_from_tf', value=False),
        Parameter('extrinsics.body_cam_xyz_m', value=[1.0, 0.0, 1.65])])
    driver = rclpy.create_node('fake_driver')
    types = {'camera_info': 'sensor_msgs/msg/CameraInfo', 'compressed':
             'sensor_msgs/msg/CompressedImage', 'imu': 'sensor_msgs/msg/Imu'}
    publishers = {topic: driver.create_publisher(
        get_message(next(t for key, t in types.items() if key in topic)), name, 100)
        for topic, name in TOPICS.items()}
    odometry, image_stamps = [], []
    driver.create_subscription(get_message('nav_msgs/msg/Odometry'), 'odom',
                               odometry.append, 100)
    tf_buffer = Buffer()
    TransformListener(tf_buffer, driver)
    executor = MultiThreadedExecutor()
    executor.add_node(node)
    executor.add_node(driver)
    spinner = threading.Thread(target=executor.spin, daemon=True)
    spinner.start()
    try:
        time.sleep(0.5)  # discovery
        previous = None
        for topic, msgtype, t_ns, raw in raw_messages():
            if previous is not None:
                time.sleep(max(0.0, (t_ns - previous) / 4e9))
            previous = t_ns
            publishers[topic].publish(deserialize_message(raw, get_message(msgtype)))
            if topic == '/camera/image_raw/compressed':
                image_stamps.append(t_ns)
        time.sleep(2.0)
        assert len(odometry) >= 0.5 * len(image_stamps)
        stamps = [m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for m in odometry]
        assert stamps == sorted(stamps) and set(stamps) <= set(image_stamps)
        last = odometry[-1]
        assert (last.header.frame_id, last.child_frame_id) == ('odom', 'base_link')
        cov = np.asarray(last.pose.covariance).reshape(6, 6)
        assert np.all(np.isfinite(cov)) and np.all(np.diag(cov) > 0)
        tf = tf_buffer.lookup_transform('odom', 'base_link', last.header.stamp)
        assert tf.transform.translation.x == pytest.approx(last.pose.pose.position.x)
        client = driver.create_client(Trigger, 'vo_node/reset')
        assert client.wait_for_service(timeout_sec=5.0)
        future = client.call_async(Trigger.Request())
        deadline = time.time() + 5.0
        while not future.done() and time.time() < deadline:
            time.sleep(0.05)
        assert future.result().success
    finally:
        executor.shutdown()
        node.destroy_node()
        driver.destroy_node()


def test_network_front_end_loads_at_start_and_a_bad_checkpoint_stops_the_node(ros, tmp_path):
    from brightvo_core.errors import ModelError
    from brightvo_core.vonet.checkpoint import save_checkpoint
    from brightvo_core.vonet.config import ModelConfig
    from brightvo_core.vonet.model import BrightVONet
    from brightvo_ros.vo_node import VoNode
    from rclpy.parameter import Parameter
    import torch

    save_checkpoint(tmp_path / 'net.safetensors', BrightVONet(ModelConfig(
        size='tiny', image_height=32, image_width=96)))
    torch.set_num_threads(2)
    node = VoNode(parameter_overrides=[
        Parameter('frontend', value='brightvo'),
        Parameter('network.checkpoint', value=str(tmp_path / 'net.safetensors'))])
    try:
        assert node.network is not None and node.network.name == 'brightvo'
    finally:
        node.destroy_node()
    with pytest.raises(ModelError, match='no such checkpoint'):
        VoNode(parameter_overrides=[
            Parameter('frontend', value='brightvo'),
            Parameter('network.checkpoint', value=str(tmp_path / 'none.safetensors'))])
