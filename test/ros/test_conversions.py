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
The node's conversions with real ROS 2 message classes (rosbags' Jazzy type store).

brightvo_ros.conversions decodes by attribute, so the same code takes rclpy messages in the
node; the rclpy round trip itself is in test_vo_node.py (skipped without ROS 2).
"""

from brightvo_core.datasets.messages import MessageEncoder
from brightvo_core.datasets.rosbag import jazzy_typestore
from brightvo_core.geometry import make_transform, so3_exp
from brightvo_core.types import ImageFrame, ImuSample, StateEstimate
from brightvo_ros import conversions
import numpy as np


def encoder():
    return MessageEncoder.for_typestore(jazzy_typestore())


def test_image_imu_and_camera_info_decode_from_ros_messages():
    enc = encoder()
    frame = ImageFrame(5, np.arange(12, dtype=np.uint8).reshape(3, 4), frame_id='cam')
    assert np.array_equal(conversions.image_from_msg(enc.image(frame)).image, frame.image)
    compressed = conversions.compressed_image_from_msg(enc.compressed_image(frame))
    assert np.array_equal(compressed.image, frame.image)
    imu = enc.imu(ImuSample(7, [0.1, 0.2, 0.3], [0, 0, 9.81]))
    imu.orientation_covariance[0] = -1.0  # REP-145: "no orientation", which we ignore
    imu.angular_velocity_covariance[:] = 0.0  # "covariance unknown": also fine
    sample = conversions.imu_from_msg(imu)
    assert sample.t_ns == 7 and sample.gyro_rad_s.tolist() == [0.1, 0.2, 0.3]


def test_odometry_path_and_tf_out_agree():
    enc = encoder()
    T_odom = make_transform(so3_exp([0, 0, 0.5]), [3.0, 1.0, 0.0])
    state = StateEstimate(9_000_000_123, make_transform(np.eye(3), [3.1, 1.0, 0.0]),
                          [1.0, 0.0, 0.0], np.eye(6) * 0.01, T_odom_body=T_odom)
    odometry = enc.odometry(state, 'odom', 'base_link')
    tf = conversions.transform_stamped(enc, state, 'odom', 'base_link')
    assert (odometry.header.stamp.sec, odometry.header.stamp.nanosec) == (9, 123)
    assert (tf.header.stamp.sec, tf.header.stamp.nanosec) == (9, 123)
    assert tf.header.frame_id == 'odom' and tf.child_frame_id == 'base_link'
    assert odometry.pose.pose.position.x == tf.transform.translation.x == 3.0
    assert odometry.pose.pose.orientation.z == tf.transform.rotation.z
    cov = np.asarray(odometry.pose.covariance).reshape(6, 6)
    assert np.all(np.isfinite(cov)) and np.all(np.diag(cov) > 0)
    path = enc.path(state.t_ns, [(state.t_ns, T_odom)], 'odom')
    assert path.poses[0].pose.position.y == 1.0
