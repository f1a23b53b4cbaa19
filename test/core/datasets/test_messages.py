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

"""Message conversion against the real ROS 2 Jazzy message classes (rosbags type store)."""

from brightvo_core.datasets.messages import (
    camera_info_from_msg,
    compressed_image_from_msg,
    gnss_from_msg,
    image_from_msg,
    imu_from_msg,
    MessageEncoder,
    odometry_from_msg,
    pose_stamped_from_msg,
    transforms_from_msg,
)
from brightvo_core.datasets.rosbag import jazzy_typestore
from brightvo_core.errors import DatasetError
from brightvo_core.geometry import covariance_gtsam_to_ros, make_transform, so3_exp
from brightvo_core.types import (
    CameraIntrinsics,
    GnssFix,
    ImageFrame,
    ImuSample,
    OdometrySample,
    StampedTransform,
    StateEstimate,
)
import numpy as np
import pytest


@pytest.fixture(scope='module')
def store():
    return jazzy_typestore()


@pytest.fixture(scope='module')
def enc(store):
    return MessageEncoder.for_typestore(store)


def raw_image(store, encoding, pixels, step=None, bigendian=0):
    """Build a sensor_msgs/Image field by field, as a camera driver would."""
    height, width = pixels.shape[:2]
    row = pixels.reshape(height, -1).view(np.uint8).reshape(height, -1)
    step = step or row.shape[1]
    padded = np.zeros((height, step), np.uint8)
    padded[:, :row.shape[1]] = row
    header = store.types['std_msgs/msg/Header'](
        stamp=store.types['builtin_interfaces/msg/Time'](sec=12, nanosec=345), frame_id='cam')
    return store.types['sensor_msgs/msg/Image'](
        header=header, height=height, width=width, encoding=encoding, is_bigendian=bigendian,
        step=step, data=padded.reshape(-1))


def test_stamp_conversion(store, enc):
    header = enc.header(12_000_000_345, 'x')
    assert (header.stamp.sec, header.stamp.nanosec) == (12, 345)
    frame = image_from_msg(raw_image(store, 'mono8', np.zeros((2, 3), np.uint8)))
    assert frame.t_ns == 12_000_000_345
    assert frame.frame_id == 'cam'


def test_rgb_family_all_decode_to_rgb(store):
    rgb = np.arange(4 * 5 * 3, dtype=np.uint8).reshape(4, 5, 3)
    alpha = np.full((4, 5, 1), 255, np.uint8)
    cases = {'rgb8': rgb, 'bgr8': rgb[:, :, ::-1].copy(),
             'rgba8': np.concatenate([rgb, alpha], axis=2),
             'bgra8': np.concatenate([rgb[:, :, ::-1], alpha], axis=2)}
    for encoding, pixels in cases.items():
        frame = image_from_msg(raw_image(store, encoding, np.ascontiguousarray(pixels)))
        assert frame.encoding == 'rgb8', encoding
        np.testing.assert_array_equal(frame.image, rgb, err_msg=encoding)


def test_mono16_both_endiannesses_and_row_padding(store):
    pixels = np.array([[1, 2, 300], [40000, 5, 65535]], dtype=np.uint16)
    little = image_from_msg(raw_image(store, 'mono16', pixels.astype('<u2'), step=8))
    big = image_from_msg(raw_image(store, 'mono16', pixels.astype('>u2'), bigendian=1))
    for frame in (little, big):
        assert frame.encoding == 'mono16'
        np.testing.assert_array_equal(frame.image, pixels)


def test_mono8_with_padded_step(store):
    pixels = np.arange(12, dtype=np.uint8).reshape(3, 4)
    frame = image_from_msg(raw_image(store, 'mono8', pixels, step=7))
    np.testing.assert_array_equal(frame.image, pixels)


def test_bad_images_name_the_field(store):
    pixels = np.zeros((3, 4), np.uint8)
    with pytest.raises(DatasetError, match="encoding: unknown encoding 'yuv422'"):
        image_from_msg(raw_image(store, 'yuv422', pixels))
    msg = raw_image(store, 'rgb8', np.zeros((3, 4, 3), np.uint8))
    msg.step = 5
    with pytest.raises(DatasetError, match=r'step: 5 bytes per row is less than width 4'):
        image_from_msg(msg)
    msg = raw_image(store, 'mono8', pixels)
    msg.data = msg.data[:-1]
    with pytest.raises(DatasetError, match=r'data: 11 bytes, expected step 4 x height 3'):
        image_from_msg(msg)


def test_image_encoder_round_trip(store, enc):
    for frame in (ImageFrame(7, np.arange(6, dtype=np.uint8).reshape(2, 3)),
                  ImageFrame(7, np.arange(6, dtype=np.uint16).reshape(2, 3) * 9000, 'mono16'),
                  ImageFrame(7, np.arange(18, dtype=np.uint8).reshape(2, 3, 3), 'rgb8')):
        msg = store.deserialize_cdr(store.serialize_cdr(enc.image(frame), 'sensor_msgs/msg/Image'),
                                    'sensor_msgs/msg/Image')
        back = image_from_msg(msg)
        assert back.encoding == frame.encoding
        np.testing.assert_array_equal(back.image, frame.image)


def test_compressed_png_round_trip_and_garbage(enc):
    rng = np.random.default_rng(0)
    for frame in (ImageFrame(3, rng.integers(0, 255, (8, 9), dtype=np.uint8)),
                  ImageFrame(3, rng.integers(0, 255, (8, 9, 3), dtype=np.uint8), 'rgb8'),
                  ImageFrame(3, rng.integers(0, 65535, (8, 9), dtype=np.uint16), 'mono16')):
        msg = enc.compressed_image(frame)
        assert 'png' in msg.format
        back = compressed_image_from_msg(msg)
        assert back.encoding == frame.encoding
        np.testing.assert_array_equal(back.image, frame.image)
    msg.data = np.frombuffer(b'not an image at all', np.uint8)
    with pytest.raises(DatasetError, match='CompressedImage.data: cannot decode'):
        compressed_image_from_msg(msg)


def test_camera_info_round_trip_and_uncalibrated(enc):
    intrinsics = CameraIntrinsics(1241, 376, 718.856, 718.856, 607.1928, 185.2157,
                                  distortion=(0.1, -0.2, 0, 0, 0), frame_id='cam0')
    msg = enc.camera_info(5, intrinsics)
    assert camera_info_from_msg(msg) == intrinsics
    assert msg.p[0] == 718.856 and msg.p[2] == 607.1928
    msg.k = np.zeros(9)
    with pytest.raises(DatasetError, match='CameraInfo.k: no valid camera matrix'):
        camera_info_from_msg(msg)


def test_imu_round_trip_and_nan(enc):
    sample = ImuSample(99, [0.1, -0.2, 0.3], [0.5, 0.0, 9.81], 'imu_link')
    msg = enc.imu(sample, gyro_variance=1e-4)
    assert msg.orientation_covariance[0] == -1.0  # REP-145: orientation not provided
    back = imu_from_msg(msg)
    assert back.t_ns == 99 and back.frame_id == 'imu_link'
    np.testing.assert_array_equal(back.gyro_rad_s, sample.gyro_rad_s)
    np.testing.assert_array_equal(back.accel_m_s2, sample.accel_m_s2)
    msg.angular_velocity.y = float('nan')
    with pytest.raises(DatasetError, match='Imu.angular_velocity: NaN'):
        imu_from_msg(msg)


def test_navsatfix_round_trip_and_no_fix(enc):
    fix = GnssFix(1, 48.1, 11.5, 520.0, np.diag([4.0, 4.0, 9.0]))
    back = gnss_from_msg(enc.navsatfix(fix))
    assert (back.t_ns, back.latitude_deg, back.longitude_deg, back.altitude_m) == (
        1, 48.1, 11.5, 520.0)
    assert back.has_fix
    np.testing.assert_array_equal(back.position_covariance_enu, np.diag([4.0, 4.0, 9.0]))
    no_fix = enc.navsatfix(GnssFix(1, 0.0, 0.0, 0.0, has_fix=False))
    assert not gnss_from_msg(no_fix).has_fix
    no_fix.latitude = float('nan')
    with pytest.raises(DatasetError, match='NavSatFix.latitude'):
        gnss_from_msg(no_fix)


def test_tf_round_trip(enc):
    T = make_transform(so3_exp([0.1, 0.2, -0.3]), [1.0, 2.0, 3.0])
    back = transforms_from_msg(enc.tf([StampedTransform(4, 'base_link', 'camera', T)]))
    assert len(back) == 1
    assert (back[0].parent_frame, back[0].child_frame, back[0].t_ns) == ('base_link', 'camera', 4)
    np.testing.assert_allclose(back[0].T_parent_child, T, atol=1e-12)


def test_odometry_carries_covariance_in_ros_order_and_body_twist(enc):
    T = make_transform(so3_exp([0, 0, np.pi / 2]), [1.0, 2.0, 0.0])  # facing +y
    gtsam_cov = np.diag([1e-4, 2e-4, 3e-4, 0.1, 0.2, 0.3])  # [rot, trans]
    state = StateEstimate(8, T, [0.0, 5.0, 0.0], covariance_gtsam_to_ros(gtsam_cov))
    msg = enc.odometry(state, 'odom', 'base_link')
    assert (msg.header.frame_id, msg.child_frame_id) == ('odom', 'base_link')
    cov = msg.pose.covariance.reshape(6, 6)
    np.testing.assert_allclose(np.diag(cov), [0.1, 0.2, 0.3, 1e-4, 2e-4, 3e-4])
    np.testing.assert_allclose([msg.twist.twist.linear.x, msg.twist.twist.linear.y], [5.0, 0.0],
                               atol=1e-12)  # forward in the body frame
    assert np.all(np.diag(msg.twist.covariance.reshape(6, 6)) > 0)  # unknown, never zero
    back = odometry_from_msg(msg)
    np.testing.assert_allclose(back.T_world_body, T, atol=1e-12)
    np.testing.assert_allclose(back.velocity_world_m_s, [0.0, 5.0, 0.0], atol=1e-12)


def test_path_and_pose_stamped(enc):
    poses = [(i, make_transform(np.eye(3), [i, 0, 0])) for i in range(3)]
    msg = enc.path(2, poses, 'odom')
    assert len(msg.poses) == 3 and msg.poses[2].pose.position.x == 2.0
    back = pose_stamped_from_msg(msg.poses[1])
    assert back.t_ns == 1 and back.velocity_world_m_s is None
    msg.poses[1].pose.orientation.w = 0.0
    with pytest.raises(DatasetError, match='PoseStamped.pose.orientation: zero quaternion'):
        pose_stamped_from_msg(msg.poses[1])


def test_ground_truth_odometry_round_trip(enc):
    sample = OdometrySample(5, make_transform(so3_exp([0.2, 0, 0]), [1, 2, 3]), [1.0, 0.5, 0.0])
    back = odometry_from_msg(enc.odometry_sample(sample))
    np.testing.assert_allclose(back.T_world_body, sample.T_world_body, atol=1e-12)
    np.testing.assert_allclose(back.velocity_world_m_s, sample.velocity_world_m_s, atol=1e-12)


def test_published_covariance_is_inflated_when_degraded_and_never_zero(enc):
    from brightvo_core.types import EstimatorStatus

    zero = np.zeros((6, 6))
    tracking = enc.odometry(StateEstimate(1, np.eye(4), np.zeros(3), np.eye(6) * 0.01),
                            'odom', 'base_link')
    degraded = enc.odometry(StateEstimate(1, np.eye(4), np.zeros(3), np.eye(6) * 0.01,
                                          status=EstimatorStatus.DEGRADED), 'odom', 'base_link')
    exact = enc.odometry(StateEstimate(1, np.eye(4), np.zeros(3), zero), 'odom', 'base_link')
    assert degraded.pose.covariance[0] == pytest.approx(10 * tracking.pose.covariance[0])
    assert np.all(np.diag(np.asarray(exact.pose.covariance).reshape(6, 6)) > 0)
