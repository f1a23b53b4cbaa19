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

Subscribes to ``image`` (or ``image/compressed``), ``camera_info``, ``imu``, the stereo
partner ``right/image`` + ``right/camera_info`` and optionally ``gnss`` (sensor_msgs/NavSatFix);
relative names, remapped in launch. Publishes ``odom`` (nav_msgs/Odometry per frame),
``odom/imu_rate`` (propagated at the IMU rate), ``path`` (nav_msgs/Path), TF
``odom -> base_link`` (where tf2_ros exists), /diagnostics and ``~/frames`` (a std_msgs/Header
per image once the estimator is done with it: its stamp, and frame_id the outcome: estimated,
no estimate, failed, dropped (busy); what ``brightvo_play --pace`` waits for); serves
``~/reset`` (std_srvs/Trigger). Callbacks only vet and hand over; the estimator runs on its
own thread (brightvo_core.online), so IMU callbacks never wait for a forward pass; frames
arriving faster than it is fast drop the oldest waiting one (counted in diagnostics).
"""

import collections
import dataclasses
import sys
import threading

from brightvo_core.errors import BrightVOError
from brightvo_core.frontends import GEOMETRIC_FRONTENDS, NETWORK_FRONTENDS
from brightvo_core.geometry import quat_xyzw_from_rotation
from brightvo_core.intake import SensorIntake
from brightvo_core.online import OnlineEstimator
from brightvo_ros import conversions
from brightvo_ros.params import declare_parameters, intrinsics_parameter, read_parameters
from brightvo_ros.tf_link import TF2_MISSING, TfLink
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from nav_msgs.msg import Odometry, Path
import rclpy
from rclpy.clock import Clock, ClockType
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, qos_profile_sensor_data, QoSProfile, ReliabilityPolicy
from rclpy.qos_overriding_options import QoSOverridingOptions  # Jazzy: not in rclpy.qos
from sensor_msgs.msg import CameraInfo, CompressedImage, Image, Imu, NavSatFix
from std_msgs.msg import Header
from std_srvs.srv import Trigger

# 400 Hz for 5 s: deep enough that no IMU sample is lost while the executor is busy
IMU_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=2000,
                     reliability=ReliabilityPolicy.BEST_EFFORT)
_STEREO_WAIT_NS = 1_000_000_000
_EARLY_IMU = 4000  # 2 s at 2 kHz: more than the initialisation window looks back
_EARLY_IMAGES = 64  # the stereo wait (1 s) of both cameras at 30 Hz
_SPIN_WAIT_S = 0.1  # how long the executor waits for work before it checks for the end


class VoNode(Node):
    """The rclpy shell around OnlineEstimator."""

    def __init__(self, estimator_on_caller=False, **node_options):
        # node_options: rclpy.node.Node keywords (parameter_overrides in tests, ...);
        # estimator_on_caller: the estimator works in whoever calls run_estimator() (main()
        # does, on the main thread), not on a thread of its own
        super().__init__('vo_node', **node_options)
        self._estimator_on_caller = estimator_on_caller
        self._estimator_ready = threading.Event()
        declare_parameters(self)
        self.config, self.options = read_parameters(self)
        self.encoder = conversions.rclpy_encoder()
        self.estimator = None
        self.counters = collections.Counter()
        # the network loads (and warms up) here, so the first frames are not the slow ones
        self.network = (self._load_network() if self.options.frontend in NETWORK_FRONTENDS
                        else None)
        # the network alone is monocular: a right camera on the bus is not its input
        self.stereo_wanted = self.options.stereo and self.options.frontend in GEOMETRIC_FRONTENDS
        self._lock = threading.Lock()
        self._path = collections.deque(maxlen=self.options.path_max_length)  # PoseStamped
        self._last_stamp_ns = None
        self._first_left_ns = None
        self._imu_frame = ''
        # images and IMU before the estimator exists: its first state needs the second of IMU
        # before the first image
        self._early_images = collections.deque(maxlen=_EARLY_IMAGES)
        self._early_imu = collections.deque(maxlen=_EARLY_IMU)
        self.intake = self._new_intake()
        self.intake.intrinsics = intrinsics_parameter(self.options)
        if self.intake.intrinsics is not None:
            self.get_logger().info('intrinsics: from the camera_intrinsics parameter')
        self.right_intake = self._new_intake()
        self.pairing = None
        self.tf = TfLink(self, publish=self.options.publish_tf,
                         listen=self.options.extrinsics_from_tf)
        if TF2_MISSING:
            self.get_logger().warning(f'{TF2_MISSING}: no TF published, extrinsics from the '
                                      'extrinsics.* parameters')
        self._make_io()
        self.get_logger().info('vo_node ready: waiting for camera_info, image and imu')

    def _new_intake(self):
        return SensorIntake(lambda: self.get_clock().now().nanoseconds, self._warn,
                            self.options.camera_info_timeout_s)

    # --- wiring ---------------------------------------------------------------------------
    def _make_io(self):
        overrides = QoSOverridingOptions.with_default_policies()
        cameras = [('', self.intake, False)]
        if self.stereo_wanted:
            cameras.append(('right/', self.right_intake, True))
        for prefix, intake, right in cameras:
            self._subscribe_camera(prefix, intake, right, overrides)
        self.create_subscription(Imu, 'imu', self._on_imu, IMU_QOS,
                                 qos_overriding_options=overrides)
        self.create_subscription(NavSatFix, 'gnss', self._on_gnss, qos_profile_sensor_data,
                                 qos_overriding_options=overrides)
        self.odom_pub = self.create_publisher(Odometry, 'odom', 10,
                                              qos_overriding_options=overrides)
        self.imu_rate_pub = self.create_publisher(Odometry, 'odom/imu_rate', 50)
        self.path_pub = self.create_publisher(Path, 'path', 1)
        self.diag_pub = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self.frames_pub = self.create_publisher(Header, '~/frames', 50)
        self.create_service(Trigger, '~/reset', self._on_reset)
        # on the steady clock: diagnostics go on while a simulated clock stands still
        self.create_timer(self.options.diagnostics_period_s, self._publish_diagnostics,
                          clock=Clock(clock_type=ClockType.STEADY_TIME))

    def _subscribe_camera(self, prefix, intake, right, overrides):
        if self.options.image_transport == 'compressed':
            self.create_subscription(
                CompressedImage, prefix + 'image/compressed',
                lambda msg: self._take_image(intake.image(msg, True), right),
                qos_profile_sensor_data, qos_overriding_options=overrides)
        else:
            self.create_subscription(
                Image, prefix + 'image', lambda msg: self._take_image(intake.image(msg), right),
                qos_profile_sensor_data, qos_overriding_options=overrides)
        self.create_subscription(CameraInfo, prefix + 'camera_info',
                                 lambda msg: self._on_camera_info(intake, msg, right),
                                 qos_profile_sensor_data, qos_overriding_options=overrides)

    def _waiting_for_right(self, frame):
        """
        With stereo on, give the right camera_info a second to show up before going mono.

        No wait when nobody publishes a right camera_info: a single camera starts at once.
        """
        if not self.stereo_wanted or self.right_intake.intrinsics is not None:
            return False
        if self.count_publishers(self.resolve_topic_name('right/camera_info')) == 0:
            return False
        self._first_left_ns = self._first_left_ns or frame.t_ns
        return frame.t_ns - self._first_left_ns < _STEREO_WAIT_NS

    def _start_estimator(self, camera_frame):
        """Build the front end and the estimator once intrinsics and extrinsics are known."""
        from brightvo_core.frontends import build_frontend
        from brightvo_core.frontends.stereo import StereoPairing

        config = self._extrinsics(camera_frame, self._imu_frame)
        self.tf.close_listener()
        right = self.right_intake.intrinsics if self.stereo_wanted else None
        frontend = build_frontend(self.options.frontend, self.intake.intrinsics, right,
                                  network=self.network)
        stereo = getattr(frontend, 'stereo', False)
        self.pairing = StereoPairing(stereo)
        self.estimator = OnlineEstimator(config, frontend, self._on_state,
                                         on_frame=self._on_frame, **self._arrival_clock())
        while self._early_imu:
            self.estimator.add_imu(self._early_imu.popleft(), propagate=False)
        if not self._estimator_on_caller:
            self.estimator.start()
        self._estimator_ready.set()
        self.get_logger().info(f'estimator started ({frontend.name} front end + IMU'
                               f'{f", baseline {frontend.baseline_m:.3f} m" if stereo else ""})')

    def _arrival_clock(self):
        """
        Return the clock that bounds an image's wait for its IMU (OnlineEstimator's now_ns).

        With use_sim_time, the replay's /clock: the wait counts in bag time, so a player held
        back (``brightvo_play --pace``) makes no image go on without IMU.
        Otherwise the estimator's monotonic default (the system clock can jump).
        """
        if not self.get_parameter('use_sim_time').value:
            return {}
        return {'now_ns': lambda: self.get_clock().now().nanoseconds}

    def _load_network(self):
        from brightvo_core.frontends.network import load_network_frontend

        network = load_network_frontend(self.config.network)
        source = self.config.network.checkpoint or 'demo checkpoint (simulator-trained)'
        self.get_logger().info(f'network front end: {source}, {self.config.network.mode}')
        return network

    def _extrinsics(self, camera_frame, imu_frame):
        """Return the config with T_body_cam / T_body_imu from TF where it has them."""
        config = self.config
        if not self.options.extrinsics_from_tf or not self.tf.available:
            why = 'extrinsics_from_tf false' if self.tf.available else 'no tf2_ros'
            self.get_logger().info(f'extrinsics: from the extrinsics.* parameters ({why})')
            return config
        base = config.frames.base_frame
        changes = {}
        for key, frame in (('cam', camera_frame), ('imu', imu_frame)):
            if not frame:
                continue
            try:
                T = self.tf.lookup(base, frame, self.options.tf_timeout_s)
            except LookupError as err:
                self.get_logger().warning(f'extrinsics: no TF {base} -> {frame} ({err}); '
                                          f'using the extrinsics.body_{key}_* parameters')
                continue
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
        self.counters['right images in' if right else 'images in'] += 1
        if self.estimator is None:
            if right or self._waiting_for_right(frame):
                # the left camera decides when (and how) the estimator starts; until then the
                # images wait, so the estimator starts on the first frame as `brightvo run` does
                # (the first frame lost moved the tracks front end's ATE by 6 %)
                self._early_images.append((frame, right))
                return
            self._start_estimator(frame.frame_id)
            while self._early_images:
                self._hand_over(*self._early_images.popleft())
        self._hand_over(frame, right)

    def _hand_over(self, frame, right):
        if right and not self.pairing.stereo:
            return  # went monocular: a late right camera is not a frame of its own
        if not right:
            if self._last_stamp_ns is not None and frame.t_ns < self._last_stamp_ns:
                self.get_logger().warning('image stamps went backwards (bag loop?): the '
                                          'estimator resets')
            self._last_stamp_ns = frame.t_ns
        for ready in self.pairing.add(frame, right):
            self.estimator.add_image(ready)

    def _on_camera_info(self, intake, msg, right):
        # a driver may send the first image just before its camera_info: that image waited
        if intake.camera_info(msg) is not None:
            self._take_image(intake.release_waiting(), right)

    def _on_imu(self, msg):
        self.counters['imu messages in'] += 1
        sample = self.intake.imu(msg)
        if sample is None:
            return
        self._imu_frame = sample.frame_id
        if self.estimator is None:
            self._early_imu.append(sample)
            return
        # propagation and its message cost more than the rest of the callback: only for
        # a listener (at 400 Hz this is what keeps the executor from starving the network)
        propagated = self.estimator.add_imu(
            sample, propagate=self.imu_rate_pub.get_subscription_count() > 0)
        if propagated is not None:
            frames = self.config.frames
            self._publish(self.imu_rate_pub, self.encoder.odometry(
                propagated, frames.odom_frame, frames.base_frame))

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
    def _publish(self, publisher, msg):
        # between a signal and the estimator's stop the context is already shut down
        if not self.context.ok():
            return
        try:
            publisher.publish(msg)
        except Exception:  # rclpy raises several types once shut down
            if self.context.ok():
                raise

    def _on_state(self, state):
        frames = self.config.frames
        self._publish(self.odom_pub, self.encoder.odometry(state, frames.odom_frame,
                                                           frames.base_frame))
        if self.tf.publishing and self.context.ok():
            self.tf.send(conversions.transform_stamped(self.encoder, state, frames.odom_frame,
                                                       frames.base_frame))
        pose = self.encoder.pose_stamped(state.t_ns, state.T_odom_body, frames.odom_frame)
        with self._lock:
            self._path.append(pose)  # built once: see MessageEncoder.path_of
            poses = list(self._path)
        self._publish(self.path_pub, self.encoder.path_of(state.t_ns, poses, frames.odom_frame))

    def _on_frame(self, t_ns, outcome):
        self._publish(self.frames_pub, self.encoder.header(t_ns, outcome))

    def diagnostics(self):
        """Return every counter of the node, its intakes and the estimator, by name."""
        values = dict(self.estimator.diagnostics()) if self.estimator else {}
        values.update(self.counters)
        values.update({f'skipped: {k}': v for k, v in self.intake.skipped.items()})
        values.update({f'skipped (right): {k}': v for k, v in self.right_intake.skipped.items()})
        values['images missing (stamp gaps)'] = self.intake.gaps.missing
        values['publish_tf'] = self.tf.status(self.options.publish_tf)
        if self.pairing is not None:
            values['camera'] = 'stereo' if self.pairing.stereo else 'monocular'
            if self.pairing.stereo:
                values['left images without their right one'] = str(self.pairing.unpaired)
        return values

    def _publish_diagnostics(self):
        try:
            self._publish(self.diag_pub, self._diagnostic_array())
        except Exception as err:  # raised here, it would end the executor: every callback
            self.get_logger().error(f'diagnostics failed: {err!r}', throttle_duration_sec=60.0)

    def _diagnostic_array(self):
        status = DiagnosticStatus(name='brightvo: vo_node', hardware_id='brightvo')
        status.level = DiagnosticStatus.OK if self.estimator else DiagnosticStatus.WARN
        status.message = 'running' if self.estimator else 'waiting for camera_info and image'
        status.values = [KeyValue(key=str(k), value=str(v))
                         for k, v in sorted(self.diagnostics().items())]
        array = DiagnosticArray()
        array.header.stamp = self.get_clock().now().to_msg()
        array.status = [status]
        return array

    def run_estimator(self):
        """Work the estimator in the calling thread until rclpy shuts down (main() does)."""
        while self.context.ok() and not self._estimator_ready.wait(0.1):
            pass
        if self.estimator is not None:
            self.estimator.run(keep_going=self.context.ok)

    def destroy_node(self):
        if self.estimator is not None:
            self.estimator.stop()
        self.tf.close_listener()
        super().destroy_node()


def _one_line(prefix, err):
    """One line of an rclpy / rcl error, without rcl's source locations."""
    text = str(err).splitlines()[0] if str(err) else type(err).__name__
    return f'vo_node: {prefix}{text.split(", at /")[0]}'


def _spin(executor, stop):
    """Execute the node's callbacks until ``stop`` is set or rclpy shuts down."""
    from rclpy._rclpy_pybind11 import RCLError

    try:
        # in short waits, so main() can end this thread before it shuts rclpy down
        while not stop.is_set() and executor.context.ok():
            executor.spin_once(timeout_sec=_SPIN_WAIT_S)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except RCLError:
        # a signal shut rclpy down between the executor's check and its next wait set (seen
        # once in CI as a traceback at SIGINT): the end of the process, not an error
        if rclpy.ok():
            raise


def main(args=None):
    from rclpy._rclpy_pybind11 import RCLError

    try:
        rclpy.init(args=args)
    except RCLError as err:  # a command line rcl cannot parse, e.g. a mixed-type list
        print(_one_line('', err), file=sys.stderr)
        return 2
    node = spinner = None
    stop = threading.Event()
    code = 0
    try:
        node = VoNode(estimator_on_caller=True)
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        # callbacks on a thread, the estimator on the main thread (see OnlineEstimator.run)
        spinner = threading.Thread(target=_spin, args=(executor, stop),
                                   name='brightvo-executor', daemon=True)
        spinner.start()
        node.run_estimator()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except BrightVOError as err:  # an invalid parameter: one clear line, non-zero exit
        print(f'vo_node: {err}', file=sys.stderr)
        code = 2
    except ParameterException as err:  # rclpy's own parameter checks
        print(_one_line('invalid parameter: ', err), file=sys.stderr)
        code = 2
    finally:
        # the executor's thread ends first, then rclpy shuts down: shut down under a waiting
        # executor, rclpy finalised its logging while the wait set was in use, and the
        # process crashed (SIGSEGV at a SIGINT, caught by faulthandler in the test suite)
        stop.set()
        if spinner is not None:
            spinner.join(2.0)
        try:
            rclpy.try_shutdown()
        except RCLError:  # a signal shut it down between try_shutdown's check and its call
            pass
        if node is not None and (spinner is None or not spinner.is_alive()):
            node.destroy_node()
    return code


def console_main():
    """
    Run main() as the vo_node console script, then exit hard.

    Interpreter teardown with torch's OpenMP threads and rclpy's C++ objects still around
    crashed (SIGSEGV) once in a few SIGINTs under load; everything is flushed and shut down by
    then, so nothing is lost by skipping it.
    """
    import faulthandler
    import os

    # should a native crash happen anyway, stderr gets every thread's Python stack
    faulthandler.enable()
    code = main()
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)


if __name__ == '__main__':
    raise SystemExit(main())
