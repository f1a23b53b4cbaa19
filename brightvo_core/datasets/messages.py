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
ROS 2 message <-> core type conversion, without rclpy.

Decoders read attributes only, so they accept messages from the rosbags type store and from
rclpy alike. Encoders build rosbags message classes (what bags are written with). Every
decoding problem raises DatasetError naming the message type and field.
"""

from brightvo_core.camera import lens_model
from brightvo_core.errors import DatasetError
from brightvo_core.geometry import make_transform, quat_xyzw_from_rotation, rotation_from_quat_xyzw
from brightvo_core.types import (
    CameraIntrinsics,
    EstimatorStatus,
    GnssFix,
    ImageFrame,
    ImuSample,
    OdometrySample,
    StampedTransform,
)
import numpy as np

# ROS encoding -> (channels, bytes per channel, core encoding, channel order to get RGB)
IMAGE_ENCODINGS = {
    'mono8': (1, 1, 'mono8', None),
    'mono16': (1, 2, 'mono16', None),
    'rgb8': (3, 1, 'rgb8', [0, 1, 2]),
    'bgr8': (3, 1, 'rgb8', [2, 1, 0]),
    'rgba8': (4, 1, 'rgb8', [0, 1, 2]),
    'bgra8': (4, 1, 'rgb8', [2, 1, 0]),
}
_NAVSAT_STATUS_NO_FIX = -1
_MIN_VARIANCE = 1e-12  # a consumer must never see a zero variance (it means "exact")
# Published covariance multipliers: consumers (robot_localization, Nav2) lean on us less when
# the estimate is only initialising, runs on IMU alone or has just been re-seeded.
STATUS_INFLATION = {EstimatorStatus.INITIALISING: 4.0, EstimatorStatus.IMU_ONLY: 4.0,
                    EstimatorStatus.DEGRADED: 10.0, EstimatorStatus.RESET: 100.0}
_UNKNOWN_COVARIANCE = 1e6  # variance reported where a field has none: "do not trust"


def stamp_to_ns(stamp):
    """builtin_interfaces/Time -> int ns."""
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def _finite(values, msgtype, field):
    values = np.asarray(values, dtype=float)
    if not np.all(np.isfinite(values)):
        raise DatasetError(f'{msgtype}.{field}: NaN or inf value')
    return values


def _vector3(v, msgtype, field):
    return _finite([v.x, v.y, v.z], msgtype, field)


def _pose_to_transform(pose, msgtype, field):
    q = _finite([pose.orientation.x, pose.orientation.y, pose.orientation.z,
                 pose.orientation.w], msgtype, f'{field}.orientation')
    if np.linalg.norm(q) < 1e-6:
        raise DatasetError(f'{msgtype}.{field}.orientation: zero quaternion')
    t = _vector3(pose.position, msgtype, f'{field}.position')
    return make_transform(rotation_from_quat_xyzw(q), t)


def _buffer(data):
    # bytes (rclpy), array.array and numpy arrays (rosbags) all expose the buffer protocol.
    return np.frombuffer(memoryview(data).cast('B'), dtype=np.uint8)


def image_from_msg(msg):
    """sensor_msgs/Image (mono8, mono16, rgb8, bgr8, rgba8, bgra8) -> ImageFrame."""
    where = 'sensor_msgs/Image'
    if msg.encoding not in IMAGE_ENCODINGS:
        raise DatasetError(f'{where}.encoding: unknown encoding {msg.encoding!r} '
                           f'(supported: {", ".join(IMAGE_ENCODINGS)})')
    channels, depth, encoding, order = IMAGE_ENCODINGS[msg.encoding]
    height, width, step = int(msg.height), int(msg.width), int(msg.step)
    if height <= 0 or width <= 0:
        raise DatasetError(f'{where}: empty image ({width}x{height})')
    if step < width * channels * depth:
        raise DatasetError(f'{where}.step: {step} bytes per row is less than width {width} x '
                           f'{channels * depth} bytes per pixel for {msg.encoding}')
    data = _buffer(msg.data)
    if data.size != step * height:
        raise DatasetError(f'{where}.data: {data.size} bytes, expected step {step} x height '
                           f'{height} = {step * height}')
    rows = data.reshape(height, step)[:, :width * channels * depth]
    if depth == 2:
        dtype = np.dtype('>u2' if msg.is_bigendian else '<u2')
        pixels = rows.copy().view(dtype).astype(np.uint16).reshape(height, width)
    else:
        pixels = rows.reshape(height, width, channels) if channels > 1 else rows
        if order is not None:
            pixels = pixels[:, :, order]
    return ImageFrame(stamp_to_ns(msg.header.stamp), pixels, encoding, msg.header.frame_id)


def compressed_image_from_msg(msg):
    """sensor_msgs/CompressedImage (PNG, JPEG: anything OpenCV decodes) -> ImageFrame."""
    import cv2  # imported here: only compressed bags need OpenCV

    data = _buffer(msg.data)
    image = cv2.imdecode(data, cv2.IMREAD_UNCHANGED) if data.size else None
    if image is None:
        raise DatasetError(f'sensor_msgs/CompressedImage.data: cannot decode {data.size} bytes '
                           f'(format {msg.format!r})')
    if image.ndim == 2:
        encoding = 'mono16' if image.dtype == np.uint16 else 'mono8'
    elif image.dtype == np.uint8:
        image = cv2.cvtColor(image, cv2.COLOR_BGRA2RGB if image.shape[2] == 4
                             else cv2.COLOR_BGR2RGB)
        encoding = 'rgb8'
    else:
        raise DatasetError(f'sensor_msgs/CompressedImage: unsupported decoded pixel type '
                           f'{image.dtype} with {image.shape[2]} channels')
    return ImageFrame(stamp_to_ns(msg.header.stamp), image, encoding, msg.header.frame_id)


def camera_info_from_msg(msg):
    """sensor_msgs/CameraInfo -> CameraIntrinsics (from K; D kept as given)."""
    k = _finite(msg.k, 'sensor_msgs/CameraInfo', 'k')
    d = _finite(msg.d, 'sensor_msgs/CameraInfo', 'd')
    r = _finite(msg.r, 'sensor_msgs/CameraInfo', 'r')
    p = _finite(msg.p, 'sensor_msgs/CameraInfo', 'p')
    if k.size != 9 or k[0] <= 0 or k[4] <= 0:
        raise DatasetError('sensor_msgs/CameraInfo.k: no valid camera matrix (uncalibrated '
                           'camera?)')
    # P all zero (some drivers): no rectified camera given, the raw K stands for it
    has_p = p.size == 12 and p[0] > 0
    # a right camera's P has Tx = -fx * baseline (the ROS stereo convention)
    baseline = max(float(-p[3] / p[0]), 0.0) if has_p else 0.0
    default_p = np.array([k[0], 0, k[2], -k[0] * baseline, 0, k[4], k[5], 0, 0, 0, 1, 0])
    has_p = has_p and not np.allclose(p, default_p, rtol=0, atol=1e-9)  # kept only if it says more
    has_r = (r.size == 9 and abs(np.linalg.det(r.reshape(3, 3)) - 1.0) < 1e-3
             and not np.allclose(r, np.eye(3).ravel(), rtol=0, atol=1e-12))
    try:
        intrinsics = CameraIntrinsics(int(msg.width), int(msg.height), k[0], k[4], k[2], k[5],
                                      msg.distortion_model, tuple(d), msg.header.frame_id,
                                      baseline, tuple(r) if has_r else (),
                                      tuple(p) if has_p else ())
    except ValueError as err:
        raise DatasetError(f'sensor_msgs/CameraInfo: {err}') from err
    lens_model(intrinsics)  # a lens the front ends cannot undo is a bad message
    return intrinsics


def imu_from_msg(msg):
    """sensor_msgs/Imu -> ImuSample (orientation, if any, is not used)."""
    gyro = _vector3(msg.angular_velocity, 'sensor_msgs/Imu', 'angular_velocity')
    accel = _vector3(msg.linear_acceleration, 'sensor_msgs/Imu', 'linear_acceleration')
    return ImuSample(stamp_to_ns(msg.header.stamp), gyro, accel, msg.header.frame_id)


def gnss_from_msg(msg):
    """sensor_msgs/NavSatFix -> GnssFix."""
    where = 'sensor_msgs/NavSatFix'
    lat, lon, alt = _finite([msg.latitude, msg.longitude, msg.altitude], where,
                            'latitude/longitude/altitude')
    cov = _finite(msg.position_covariance, where, 'position_covariance').reshape(3, 3)
    try:
        return GnssFix(stamp_to_ns(msg.header.stamp), float(lat), float(lon), float(alt), cov,
                       int(msg.status.status) > _NAVSAT_STATUS_NO_FIX, msg.header.frame_id)
    except ValueError as err:
        raise DatasetError(f'{where}: {err}') from err


def transforms_from_msg(msg):
    """tf2_msgs/TFMessage -> tuple of StampedTransform."""
    out = []
    for i, ts in enumerate(msg.transforms):
        tr = ts.transform
        q = _finite([tr.rotation.x, tr.rotation.y, tr.rotation.z, tr.rotation.w],
                    'tf2_msgs/TFMessage', f'transforms[{i}].transform.rotation')
        if np.linalg.norm(q) < 1e-6:
            raise DatasetError(f'tf2_msgs/TFMessage.transforms[{i}]: zero quaternion')
        t = _vector3(tr.translation, 'tf2_msgs/TFMessage', f'transforms[{i}].translation')
        T = make_transform(rotation_from_quat_xyzw(q), t)
        out.append(StampedTransform(stamp_to_ns(ts.header.stamp), ts.header.frame_id,
                                    ts.child_frame_id, T))
    return tuple(out)


def odometry_from_msg(msg):
    """nav_msgs/Odometry -> OdometrySample (twist, given in the child frame, rotated to world)."""
    T = _pose_to_transform(msg.pose.pose, 'nav_msgs/Odometry', 'pose.pose')
    v_body = _vector3(msg.twist.twist.linear, 'nav_msgs/Odometry', 'twist.twist.linear')
    return OdometrySample(stamp_to_ns(msg.header.stamp), T, T[:3, :3] @ v_body,
                          msg.header.frame_id, msg.child_frame_id)


def pose_stamped_from_msg(msg):
    """geometry_msgs/PoseStamped -> OdometrySample without velocity."""
    T = _pose_to_transform(msg.pose, 'geometry_msgs/PoseStamped', 'pose')
    return OdometrySample(stamp_to_ns(msg.header.stamp), T, None, msg.header.frame_id, '')


DECODERS = {
    'sensor_msgs/msg/Image': image_from_msg,
    'sensor_msgs/msg/CompressedImage': compressed_image_from_msg,
    'sensor_msgs/msg/CameraInfo': camera_info_from_msg,
    'sensor_msgs/msg/Imu': imu_from_msg,
    'sensor_msgs/msg/NavSatFix': gnss_from_msg,
    'tf2_msgs/msg/TFMessage': transforms_from_msg,
    'nav_msgs/msg/Odometry': odometry_from_msg,
    'geometry_msgs/msg/PoseStamped': pose_stamped_from_msg,
}


class MessageEncoder:
    """
    Builds ROS 2 messages from core types.

    ``message_class`` maps a type name ('nav_msgs/msg/Odometry') to its class: a rosbags type
    store's ``types.__getitem__`` for bags, rosidl's ``get_message`` in the node. Both take
    the fields as keyword arguments.
    """

    def __init__(self, message_class):
        self._class = message_class

    @classmethod
    def for_typestore(cls, typestore):
        return cls(typestore.types.__getitem__)

    def _new(self, msgtype, **fields):
        return self._class(msgtype)(**fields)

    def header(self, t_ns, frame_id):
        sec, nanosec = divmod(int(t_ns), 1_000_000_000)
        stamp = self._new('builtin_interfaces/msg/Time', sec=sec, nanosec=nanosec)
        return self._new('std_msgs/msg/Header', stamp=stamp, frame_id=frame_id)

    def _vector3(self, v):
        return self._new('geometry_msgs/msg/Vector3', x=float(v[0]), y=float(v[1]),
                         z=float(v[2]))

    def _quaternion(self, R):
        x, y, z, w = quat_xyzw_from_rotation(R)
        return self._new('geometry_msgs/msg/Quaternion', x=x, y=y, z=z, w=w)

    def _pose(self, T):
        t = T[:3, 3]
        point = self._new('geometry_msgs/msg/Point', x=t[0], y=t[1], z=t[2])
        return self._new('geometry_msgs/msg/Pose', position=point,
                         orientation=self._quaternion(T[:3, :3]))

    def image(self, frame):
        """Build a sensor_msgs/Image from an ImageFrame (little-endian for mono16)."""
        pixels = frame.image.astype('<u2') if frame.encoding == 'mono16' else frame.image
        data = np.frombuffer(np.ascontiguousarray(pixels).tobytes(), dtype=np.uint8)
        return self._new('sensor_msgs/msg/Image', header=self.header(frame.t_ns, frame.frame_id),
                         height=frame.height, width=frame.width, encoding=frame.encoding,
                         is_bigendian=0, step=data.size // frame.height, data=data)

    def compressed_image(self, frame):
        """Build a PNG sensor_msgs/CompressedImage (format string as image_transport writes it)."""
        import cv2

        pixels = frame.image
        packed = 'bgr8' if frame.encoding == 'rgb8' else frame.encoding
        if frame.encoding == 'rgb8':
            pixels = cv2.cvtColor(pixels, cv2.COLOR_RGB2BGR)
        ok, png = cv2.imencode('.png', pixels)
        if not ok:
            raise DatasetError(f'cannot PNG-encode image at t={frame.t_ns} ns')
        return self._new('sensor_msgs/msg/CompressedImage',
                         header=self.header(frame.t_ns, frame.frame_id),
                         format=f'{frame.encoding}; png compressed {packed}',
                         data=png.reshape(-1))

    def camera_info(self, t_ns, intrinsics):
        """
        Build a sensor_msgs/CameraInfo: K and D of the raw image, R and P of the rectified one.

        Without a rectification given, R = I and P = [K | Tx]: a stereo right camera
        (baseline_m > 0) gets Tx = -fx * baseline, as ROS has it.
        """
        fx, fy, cx, cy = intrinsics.fx, intrinsics.fy, intrinsics.cx, intrinsics.cy
        roi = self._new('sensor_msgs/msg/RegionOfInterest', x_offset=0, y_offset=0, height=0,
                        width=0, do_rectify=False)
        return self._new(
            'sensor_msgs/msg/CameraInfo', header=self.header(t_ns, intrinsics.frame_id),
            height=intrinsics.height, width=intrinsics.width,
            distortion_model=intrinsics.distortion_model,
            d=np.array(intrinsics.distortion, dtype=float),
            k=np.array([fx, 0, cx, 0, fy, cy, 0, 0, 1], dtype=float),
            r=intrinsics.R.reshape(-1), p=intrinsics.P.reshape(-1),
            binning_x=0, binning_y=0, roi=roi)

    def imu(self, sample, gyro_variance=0.0, accel_variance=0.0):
        """Build a sensor_msgs/Imu; orientation marked absent (covariance[0] = -1)."""
        no_orientation = np.zeros(9)
        no_orientation[0] = -1.0
        return self._new(
            'sensor_msgs/msg/Imu', header=self.header(sample.t_ns, sample.frame_id),
            orientation=self._new('geometry_msgs/msg/Quaternion', x=0.0, y=0.0, z=0.0, w=1.0),
            orientation_covariance=no_orientation,
            angular_velocity=self._vector3(sample.gyro_rad_s),
            angular_velocity_covariance=np.eye(3).reshape(-1) * gyro_variance,
            linear_acceleration=self._vector3(sample.accel_m_s2),
            linear_acceleration_covariance=np.eye(3).reshape(-1) * accel_variance)

    def navsatfix(self, fix):
        """Build a sensor_msgs/NavSatFix with a known covariance."""
        status = self._new('sensor_msgs/msg/NavSatStatus',
                           status=0 if fix.has_fix else _NAVSAT_STATUS_NO_FIX, service=1)
        return self._new('sensor_msgs/msg/NavSatFix', header=self.header(fix.t_ns, fix.frame_id),
                         status=status, latitude=fix.latitude_deg, longitude=fix.longitude_deg,
                         altitude=fix.altitude_m,
                         position_covariance=fix.position_covariance_enu.reshape(-1).copy(),
                         position_covariance_type=3)

    def transform_stamped(self, transform):
        """Build a geometry_msgs/TransformStamped from a StampedTransform."""
        T = transform.T_parent_child
        body = self._new('geometry_msgs/msg/Transform', translation=self._vector3(T[:3, 3]),
                         rotation=self._quaternion(T[:3, :3]))
        return self._new('geometry_msgs/msg/TransformStamped',
                         header=self.header(transform.t_ns, transform.parent_frame),
                         child_frame_id=transform.child_frame, transform=body)

    def tf(self, transforms):
        """Build a tf2_msgs/TFMessage from StampedTransforms."""
        return self._new('tf2_msgs/msg/TFMessage',
                         transforms=[self.transform_stamped(t) for t in transforms])

    def odometry(self, state, odom_frame, base_frame):
        """
        Build a nav_msgs/Odometry from a StateEstimate: its continuous odom pose.

        The covariance is the odom pose's (StateEstimate.odom_covariance_ros), inflated when
        the estimate is worth less than usual (STATUS_INFLATION) and never has a zero on its
        diagonal. The twist is the body-frame velocity, as REP-105 puts it in the child frame;
        a twist covariance the estimate lacks is marked unknown (large).
        """
        R = state.T_world_body[:3, :3]
        twist = self._new('geometry_msgs/msg/Twist',
                          linear=self._vector3(R.T @ state.velocity_world_m_s),
                          angular=self._vector3(np.zeros(3)))
        twist_cov = (state.twist_covariance_ros if state.twist_covariance_ros is not None
                     else np.eye(6) * _UNKNOWN_COVARIANCE)
        inflation = STATUS_INFLATION.get(state.status, 1.0)
        pose_cov = inflation * np.array(state.odom_covariance_ros)
        pose_cov += np.eye(6) * _MIN_VARIANCE
        twist_cov = inflation * np.array(twist_cov) + np.eye(6) * _MIN_VARIANCE
        return self._new(
            'nav_msgs/msg/Odometry', header=self.header(state.t_ns, odom_frame),
            child_frame_id=base_frame,
            pose=self._new('geometry_msgs/msg/PoseWithCovariance',
                           pose=self._pose(state.T_odom_body),
                           covariance=pose_cov.reshape(-1)),
            twist=self._new('geometry_msgs/msg/TwistWithCovariance', twist=twist,
                            covariance=np.array(twist_cov).reshape(-1)))

    def odometry_sample(self, sample):
        """Build a nav_msgs/Odometry from an OdometrySample (ground truth: zero covariance)."""
        velocity = (np.zeros(3) if sample.velocity_world_m_s is None
                    else sample.T_world_body[:3, :3].T @ sample.velocity_world_m_s)
        twist = self._new('geometry_msgs/msg/Twist', linear=self._vector3(velocity),
                          angular=self._vector3(np.zeros(3)))
        return self._new(
            'nav_msgs/msg/Odometry', header=self.header(sample.t_ns, sample.frame_id),
            child_frame_id=sample.child_frame_id,
            pose=self._new('geometry_msgs/msg/PoseWithCovariance',
                           pose=self._pose(sample.T_world_body), covariance=np.zeros(36)),
            twist=self._new('geometry_msgs/msg/TwistWithCovariance', twist=twist,
                            covariance=np.zeros(36)))

    def pose_stamped(self, t_ns, T, frame_id):
        return self._new('geometry_msgs/msg/PoseStamped', header=self.header(t_ns, frame_id),
                         pose=self._pose(T))

    def path(self, t_ns, poses, frame_id):
        """Build a nav_msgs/Path from (t_ns, T_world_body) pairs."""
        return self.path_of(t_ns, [self.pose_stamped(t, T, frame_id) for t, T in poses],
                            frame_id)

    def path_of(self, t_ns, pose_stamped_msgs, frame_id):
        """
        Build a nav_msgs/Path from geometry_msgs/PoseStamped messages built before.

        A node's path grows by one pose a frame: building each pose's message once keeps the
        cost per frame flat (building 2000 of them again took 55 ms, more than a frame).
        """
        return self._new('nav_msgs/msg/Path', header=self.header(t_ns, frame_id),
                         poses=list(pose_stamped_msgs))
