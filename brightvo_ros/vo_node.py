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
``ros2 run brightvo_ros vo_node``: visual-inertial odometry for a navigation stack.

Subscribes to ``image`` (or ``image/compressed``), ``camera_info``, ``imu`` and optionally
``gnss`` (sensor_msgs/NavSatFix); relative names, remapped in launch. Publishes ``odom``
(nav_msgs/Odometry per frame), ``odom/imu_rate`` (propagated at the IMU rate), ``path``
(nav_msgs/Path), TF ``odom -> base_link`` and /diagnostics; serves ``~/reset``
(std_srvs/Trigger). Callbacks only vet and hand over; the estimator runs on its own thread
(brightvo_core.online), so IMU callbacks never wait for a forward pass, and a frame arriving
while one is processed replaces the waiting one (counted in diagnostics).
"""

import collections
import dataclasses
import threading

from brightvo_core.errors import BrightVOError
from brightvo_core.geometry import make_transform, quat_xyzw_from_rotation, rotation_from_quat_xyzw
from brightvo_core.intake import SensorIntake
from brightvo_core.online import OnlineEstimator
from brightvo_ros import conversions
from brightvo_ros.params import declare_parameters, intrinsics_parameter, read_parameters
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from nav_msgs.msg import Odometry, Path
import rclpy
from rclpy.duration import Duration
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import (
    HistoryPolicy,
    qos_profile_sensor_data,
    QoSOverridingOptions,
    QoSProfile,
    ReliabilityPolicy,
)
from rclpy.time import Time
from sensor_msgs.msg import CameraInfo, CompressedImage, Image, Imu, NavSatFix
from std_srvs.srv import Trigger
from tf2_ros import Buffer, TransformBroadcaster, TransformListener

# 400 Hz for 5 s: deep enough that no IMU sample is lost while the executor is busy
IMU_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=2000,
                     reliability=ReliabilityPolicy.BEST_EFFORT)
_STEREO_WAIT_NS = 1_000_000_000


class VoNode(Node):
    """The rclpy shell around OnlineEstimator."""

    def __init__(self, **node_options):
        # node_options: rclpy.node.Node keywords (parameter_overrides in tests, ...)
        super().__init__('vo_node', **node_options)
        declare_parameters(self)
        self.config, self.options = read_parameters(self)
        self.encoder = conversions.rclpy_encoder()
        self.estimator = None
        self.intrinsics = None
        # the network loads (and warms up) here, so the first frames are not the slow ones
        self.network = self._load_network() if self.options.frontend == 'brightvo' else None
        self._lock = threading.Lock()
        self._path = collections.deque(maxlen=self.options.path_max_length)
        self._last_stamp_ns = None
        self.intake = SensorIntake(lambda: self.get_clock().now().nanoseconds, self._warn,
                                   self.options.camera_info_timeout_s)
        self.intake.intrinsics = intrinsics_parameter(self.options)
        if self.intake.intrinsics is not None:
            self.get_logger().info('intrinsics: from the camera_intrinsics parameter')
        self.right_intake = SensorIntake(lambda: self.get_clock().now().nanoseconds, self._warn,
                                         self.options.camera_info_timeout_s)
        self.pairing = None
        self._make_io()
        self.get_logger().info('vo_node ready: waiting for camera_info, image and imu')

    # --- wiring ---------------------------------------------------------------------------
    def _make_io(self):
        overrides = QoSOverridingOptions.with_default_policies()
        compressed = self.options.image_transport == 'compressed'
        for prefix, intake in (('', self.intake), ('right/', self.right_intake)):
            if prefix and not self.options.stereo:
                continue
            right = bool(prefix)
            if compressed:
                self.create_subscription(
                    CompressedImage, prefix + 'image/compressed',
                    lambda msg, i=intake, r=right: self._take_image(i.image(msg, True), r),
                    qos_profile_sensor_data, qos_overriding_options=overrides)
            else:
                self.create_subscription(
                    Image, prefix + 'image',
                    lambda msg, i=intake, r=right: self._take_image(i.image(msg), r),
                    qos_profile_sensor_data, qos_overriding_options=overrides)
            self.create_subscription(CameraInfo, prefix + 'camera_info', intake.camera_info,
                                     qos_profile_sensor_data, qos_overriding_options=overrides)
        self.create_subscription(Imu, 'imu', self._on_imu, IMU_QOS,
                                 qos_overriding_options=overrides)
        self.create_subscription(NavSatFix, 'gnss', self._on_gnss, qos_profile_sensor_data,
                                 qos_overriding_options=overrides)
        self.odom_pub = self.create_publisher(Odometry, 'odom', 10,
                                              qos_overriding_options=overrides)
        self.imu_rate_pub = self.create_publisher(Odometry, 'odom/imu_rate', 50)
        self.path_pub = self.create_publisher(Path, 'path', 1)
        self.diag_pub = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self.tf_broadcaster = TransformBroadcaster(self) if self.options.publish_tf else None
        self.tf_buffer = Buffer()
        # its own thread: the one-time lookup at start must not starve the /tf_static callback
        self.tf_listener = TransformListener(self.tf_buffer, self, spin_thread=True)
        self.create_service(Trigger, '~/reset', self._on_reset)
        self.create_timer(self.options.diagnostics_period_s, self._publish_diagnostics)

    def _waiting_for_right(self, frame):
        """With stereo on, give the right camera_info a second to show up before going mono."""
        if not self.options.stereo or self.right_intake.intrinsics is not None:
            return False
        self._first_left_ns = getattr(self, '_first_left_ns', None) or frame.t_ns
        return frame.t_ns - self._first_left_ns < _STEREO_WAIT_NS

    def _start_estimator(self, camera_frame, imu_frame):
        """Build the front end and the estimator once intrinsics and extrinsics are known."""
        from brightvo_core.frontends.geometric import GeometricFrontend
        from brightvo_core.frontends.stereo import StereoFrontend, StereoPairing

        config = self._extrinsics(camera_frame, imu_frame)
        right = self.right_intake.intrinsics
        stereo = (self.network is None and self.options.stereo and right is not None
                  and right.baseline_m > 0)
        frontend = self.network or (StereoFrontend(self.intrinsics, right.baseline_m) if stereo
                                    else GeometricFrontend(self.intrinsics))
        self.pairing = StereoPairing(stereo)
        self.estimator = OnlineEstimator(config, frontend, self._on_state)
        self.estimator.start()
        self.get_logger().info(f'estimator started ({frontend.name} front end + IMU'
                               f'{f", baseline {right.baseline_m:.3f} m" if stereo else ""})')

    def _load_network(self):
        from brightvo_core.frontends.network import load_network_frontend

        network = load_network_frontend(self.config.network)
        source = self.config.network.checkpoint or 'demo checkpoint (simulator-trained)'
        self.get_logger().info(f'network front end: {source}, {self.config.network.mode}')
        return network

    def _extrinsics(self, camera_frame, imu_frame):
        config = self.config
        if not self.options.extrinsics_from_tf:
            self.get_logger().info('extrinsics: from parameters (extrinsics_from_tf false)')
            return config
        base = config.frames.base_frame
        changes = {}
        for key, frame in (('cam', camera_frame), ('imu', imu_frame)):
            if not frame:
                continue
            try:
                tf = self.tf_buffer.lookup_transform(
                    base, frame, Time(), timeout=Duration(seconds=self.options.tf_timeout_s))
            except Exception as err:  # tf2 raises several lookup exception types
                self.get_logger().warning(f'extrinsics: no TF {base} -> {frame} ({err}); '
                                          f'using the extrinsics.body_{key}_* parameters')
                continue
            t, q = tf.transform.translation, tf.transform.rotation
            T = make_transform(rotation_from_quat_xyzw([q.x, q.y, q.z, q.w]), [t.x, t.y, t.z])
            changes[f'body_{key}_xyz_m'] = tuple(float(v) for v in T[:3, 3])
            changes[f'body_{key}_quat_xyzw'] = tuple(float(v)
                                                     for v in quat_xyzw_from_rotation(T[:3, :3]))
            self.get_logger().info(f'extrinsics: {base} -> {frame} from TF')
        return dataclasses.replace(config, extrinsics=dataclasses.replace(config.extrinsics,
                                                                          **changes))

    # --- callbacks (thin: vet, hand over) -------------------------------------------------
    def _warn(self, text):
        self.get_logger().warning(text, throttle_duration_sec=5.0)

    def _take_image(self, frame, right=False):
        if frame is None:
            return
        if self.estimator is None:
            if right or self._waiting_for_right(frame):
                return  # the left camera decides when (and how) the estimator starts
            self.intrinsics = self.intake.intrinsics
            self._start_estimator(frame.frame_id, self._imu_frame)
        if not right:
            if self._last_stamp_ns is not None and frame.t_ns < self._last_stamp_ns:
                self.get_logger().warning('image stamps went backwards (bag loop?): the '
                                          'estimator resets')
            self._last_stamp_ns = frame.t_ns
        for ready in self.pairing.add(frame, right):
            self.estimator.add_image(ready)

    _imu_frame = ''

    def _on_imu(self, msg):
        sample = self.intake.imu(msg)
        if sample is None:
            return
        self._imu_frame = sample.frame_id
        if self.estimator is None:
            return
        propagated = self.estimator.add_imu(sample)
        if propagated is not None:
            frames = self.config.frames
            self.imu_rate_pub.publish(self.encoder.odometry(propagated, frames.odom_frame,
                                                            frames.base_frame))

    def _on_gnss(self, msg):
        fix = self.intake.gnss(msg)
        if fix is not None and self.estimator is not None:
            self.estimator.add_gnss(fix)

    def _on_reset(self, request, response):
        if self.estimator is not None:
            self.estimator.reset('~/reset service')
        response.success = True
        response.message = 'estimator reset' if self.estimator else 'nothing to reset yet'
        return response

    # --- output (estimator thread) --------------------------------------------------------
    def _on_state(self, state):
        frames = self.config.frames
        self.odom_pub.publish(self.encoder.odometry(state, frames.odom_frame,
                                                    frames.base_frame))
        if self.tf_broadcaster is not None:
            self.tf_broadcaster.sendTransform(conversions.transform_stamped(
                self.encoder, state, frames.odom_frame, frames.base_frame))
        with self._lock:
            self._path.append((state.t_ns, state.T_odom_body))
            poses = list(self._path)
        self.path_pub.publish(self.encoder.path(state.t_ns, poses, frames.odom_frame))

    def _publish_diagnostics(self):
        status = DiagnosticStatus(name='brightvo: vo_node', hardware_id='brightvo')
        values = dict(self.estimator.diagnostics()) if self.estimator else {}
        values.update({f'skipped: {k}': v for k, v in self.intake.skipped.items()})
        values.update({f'skipped (right): {k}': v for k, v in self.right_intake.skipped.items()})
        status.level = DiagnosticStatus.OK if self.estimator else DiagnosticStatus.WARN
        status.message = 'running' if self.estimator else 'waiting for camera_info and image'
        status.values = [KeyValue(key=str(k), value=str(v)) for k, v in sorted(values.items())]
        array = DiagnosticArray()
        array.header.stamp = self.get_clock().now().to_msg()
        array.status = [status]
        self.diag_pub.publish(array)

    def destroy_node(self):
        if self.estimator is not None:
            self.estimator.stop()
        super().destroy_node()


def main(args=None):
    rclpy.init(args=args)
    node = None
    try:
        node = VoNode()
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except BrightVOError as err:  # an invalid parameter: one clear line, non-zero exit
        print(f'vo_node: {err}')
        return 2
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
