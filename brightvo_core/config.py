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
Typed configuration: the single source of defaults for the node and the CLI.

A config is a tree of frozen dataclasses. Files are YAML, either plain nested sections
(``topics: {imu: /imu}``) or a ROS 2 parameter file (``vo_node: {ros__parameters: ...}``) with
nested or dotted names, so one file serves ``brightvo run`` and ``ros2 run``. Every value is
checked on load; an error names the file and the dotted parameter.
"""

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path
import typing

from brightvo_core.errors import ConfigError
import yaml

ALIGNMENTS = ('se3', 'sim3', 'none')
# Parameters only the ROS node has (brightvo_ros.params.NodeOptions): a shared parameter file
# may set them, and everything outside the node passes over them.
NODE_ONLY_PARAMETERS = ('image_transport', 'publish_tf', 'frontend', 'path_max_length',
                        'extrinsics_from_tf', 'tf_timeout_s', 'diagnostics_period_s',
                        'camera_info_timeout_s', 'camera_intrinsics', 'stereo',
                        'use_sim_time')
RPE_UNITS = ('frames', 'm')
# the network Predictor's precision modes (brightvo_core.vonet.predictor; measured by bench)
INFERENCE_MODES = ('fp32', 'bf16', 'compile', 'compile-bf16', 'int8')
BACKEND_MODES = ('fused', 'vo', 'imu')


@dataclass(frozen=True)
class TopicsConfig:
    """Topic names in bags and on the ROS graph (the node's are relative and remapped)."""

    image: str = '/camera/image_raw'
    camera_info: str = '/camera/camera_info'
    # the right camera of a stereo pair, used when the bag has it (classical front end)
    right_image: str = '/camera/right/image_raw'
    right_camera_info: str = '/camera/right/camera_info'
    imu: str = '/imu/data'
    gnss: str = '/gnss/fix'
    ground_truth: str = '/ground_truth/odom'
    tf_static: str = '/tf_static'
    odom: str = '/brightvo/odom'
    path: str = '/brightvo/path'

    def validate(self):
        for f in dataclasses.fields(self):
            name = getattr(self, f.name)
            if not name or ' ' in name:
                raise ConfigError(f'topics.{f.name}: {name!r} is not a valid topic name')


@dataclass(frozen=True)
class FramesConfig:
    """TF frame names (REP-105: odom -> base_link)."""

    odom_frame: str = 'odom'
    base_frame: str = 'base_link'

    def validate(self):
        if self.odom_frame == self.base_frame:
            raise ConfigError('frames: odom_frame and base_frame must differ')


@dataclass(frozen=True)
class EvaluationConfig:
    """How trajectories are compared (``brightvo evaluate`` and the metrics of ``run``)."""

    alignment: str = 'se3'
    rpe_delta: float = 1.0
    rpe_unit: str = 'frames'
    max_time_difference_s: float = 0.01

    def validate(self):
        if self.alignment not in ALIGNMENTS:
            raise ConfigError(f'evaluation.alignment: {self.alignment!r} not in {ALIGNMENTS}')
        if self.rpe_unit not in RPE_UNITS:
            raise ConfigError(f'evaluation.rpe_unit: {self.rpe_unit!r} not in {RPE_UNITS}')
        if not self.rpe_delta > 0:
            raise ConfigError(f'evaluation.rpe_delta: must be > 0, got {self.rpe_delta}')
        if self.rpe_unit == 'frames' and self.rpe_delta != int(self.rpe_delta):
            raise ConfigError('evaluation.rpe_delta: must be a whole number of frames')
        if not self.max_time_difference_s >= 0:
            raise ConfigError('evaluation.max_time_difference_s: must be >= 0')


def _check_positive(section, obj, names):
    for name in names:
        if not getattr(obj, name) > 0:
            raise ConfigError(f'{section}.{name}: must be > 0, got {getattr(obj, name)}')


def _check_vector(section, name, values, size):
    if len(values) != size:
        raise ConfigError(f'{section}.{name}: expected {size} numbers, got {len(values)}')


@dataclass(frozen=True)
class ImuConfig:
    """
    IMU noise model and input checks; the defaults are those of an automotive MEMS IMU.

    Densities are continuous-time: white noise per sqrt(Hz), bias random walks per sqrt(Hz).
    """

    gyro_noise_rad_s_sqrthz: float = 2.4e-4
    accel_noise_m_s2_sqrthz: float = 1.7e-3
    gyro_bias_walk_rad_s2_sqrthz: float = 2.0e-5
    accel_bias_walk_m_s3_sqrthz: float = 3.0e-4
    gravity_m_s2: float = 9.81
    # samples may arrive this much out of order (driver threads, bag merges) and still be used
    reorder_window_s: float = 0.05
    # beyond a real sensor's range: a sample outside is corrupt, not a hard manoeuvre
    max_gyro_rad_s: float = 35.0
    max_accel_m_s2: float = 160.0
    # a longer silence between two samples is an IMU gap: that keyframe goes without IMU
    max_gap_s: float = 0.1
    # the IMU's stamps minus the camera's for the same instant (its own clock, a driver's
    # fixed latency): IMU stamps are moved by this onto the camera's clock
    time_offset_s: float = 0.0
    # how long (arrival time) an image waits for the IMU to cover its stamp before it goes
    # on without (counted): bounds the latency a stalled IMU adds. A healthy one covers the
    # image within a sample period; 50 ms was too short on a loaded 2-core machine
    max_wait_s: float = 0.1

    def validate(self):
        _check_positive('imu', self, [f.name for f in dataclasses.fields(self) if f.name not in
                                      ('reorder_window_s', 'time_offset_s', 'max_wait_s')])
        if self.reorder_window_s < 0 or self.max_wait_s < 0:
            raise ConfigError('imu.reorder_window_s and imu.max_wait_s: must be >= 0')
        if abs(self.time_offset_s) > 1.0:
            raise ConfigError(f'imu.time_offset_s: {self.time_offset_s} s is not a clock '
                              'offset between two sensors of one robot (|offset| <= 1 s)')


@dataclass(frozen=True)
class ExtrinsicsConfig:
    """
    Sensor mounting on the body (base_link): T_body_cam (camera optical frame) and T_body_imu.

    The camera default is a forward-looking camera at the body origin (optical z = body x).
    """

    body_cam_xyz_m: tuple[float, ...] = (0.0, 0.0, 0.0)
    body_cam_quat_xyzw: tuple[float, ...] = (-0.5, 0.5, -0.5, 0.5)
    body_imu_xyz_m: tuple[float, ...] = (0.0, 0.0, 0.0)
    body_imu_quat_xyzw: tuple[float, ...] = (0.0, 0.0, 0.0, 1.0)
    body_gnss_xyz_m: tuple[float, ...] = (0.0, 0.0, 0.0)  # the GNSS antenna's lever arm

    def validate(self):
        for name, size in (('body_cam_xyz_m', 3), ('body_cam_quat_xyzw', 4),
                           ('body_imu_xyz_m', 3), ('body_imu_quat_xyzw', 4),
                           ('body_gnss_xyz_m', 3)):
            _check_vector('extrinsics', name, getattr(self, name), size)
        for name in ('body_cam_quat_xyzw', 'body_imu_quat_xyzw'):
            norm = sum(v * v for v in getattr(self, name)) ** 0.5
            if abs(norm - 1.0) > 1e-3:
                raise ConfigError(f'extrinsics.{name}: not a unit quaternion (norm {norm:.6f})')

    @property
    def T_body_cam(self):
        return _transform(self.body_cam_xyz_m, self.body_cam_quat_xyzw)

    @property
    def T_body_imu(self):
        return _transform(self.body_imu_xyz_m, self.body_imu_quat_xyzw)


def _transform(xyz, quat_xyzw):
    from brightvo_core.geometry import make_transform, rotation_from_quat_xyzw

    return make_transform(rotation_from_quat_xyzw(quat_xyzw), xyz)


@dataclass(frozen=True)
class NetworkConfig:
    """The BrightVO network front end (used when the front end is ``brightvo``)."""

    # safetensors checkpoint; empty: the demo checkpoint shipped with the package
    checkpoint: str = ''
    mode: str = 'fp32'
    threads: int = 2

    def validate(self):
        if self.mode not in INFERENCE_MODES:
            raise ConfigError(f'network.mode: {self.mode!r} is not one of '
                              f'{", ".join(INFERENCE_MODES)}')
        if self.threads < 1:
            raise ConfigError(f'network.threads: {self.threads} must be >= 1')


@dataclass(frozen=True)
class BackendConfig:
    """The sliding-window smoother, its initialisation and its failure checks."""

    # fused: front end + IMU; vo: front end only; imu: IMU dead reckoning (for comparisons)
    mode: str = 'fused'
    # 1.5 s: the landmarks' 1 s of observations and half a second of IMU before them.
    # Against 2 s, 28 % fewer factors in the window at the same ATE (60 s drives, tracks)
    lag_s: float = 1.5
    # QR: measured robust without an absolute reference where Cholesky became indeterminate
    factorization: str = 'QR'
    # ISAM2 relinearises a variable once its estimate moved this far from the point it was
    # linearised at (tangent units: rad, m, m/s). A point from a stereo depth, metres
    # uncertain along its ray, waits for stereo_point_relinearize_m. 60 s stereo + IMU drives,
    # odometry ATE day / dusk / night / rain: 0.272 / 0.454 / 0.749 / 0.756 m at 0.01 m,
    # 0.253 / 0.434 / 0.709 / 0.750 m at 0.1 m; 0.2 m was better still on those (0.19 / 0.44 /
    # 0.68 / 0.69 m) but a start while cruising ended 0.63 m off against 0.24 m. A single
    # camera's points keep the common threshold (at 0.2 m by day: 1.06 m against 0.51 m)
    relinearize_threshold: float = 0.01
    stereo_point_relinearize_m: float = 0.1
    # The first state fixes the odom frame's origin and yaw; roll/pitch come from gravity.
    prior_position_sigma_m: float = 1e-3
    prior_yaw_sigma_rad: float = 1e-3
    prior_roll_pitch_sigma_rad: float = 0.02
    prior_velocity_sigma_m_s: float = 0.05
    moving_start_velocity_sigma_m_s: float = 1.0
    prior_gyro_bias_sigma_rad_s: float = 5e-3
    prior_accel_bias_sigma_m_s2: float = 0.1
    # One camera + IMU on feature tracks alone (not hybrid, whose network measures the
    # scale): the published position covariance is this times the smoother's. The scale
    # rests on the tracks' flow, and in the dark KLT's tracks keep a few percent less of it
    # than the truth (session 27), a bias that no factor models and the smoother's marginal
    # therefore leaves out. Calibrated on the 60 s drives of seeds 1-8 (day, dusk, night):
    # their mean position NEES 5.24 -> 3, the value of a consistent estimator; checked on
    # seeds 9-16 (README, session 28)
    mono_position_variance_scale: float = 1.75
    init_window_s: float = 1.0
    # one camera + IMU from a moving start (backend.inertial_alignment): the first tracks are
    # solved for scale, gravity, velocity and biases over a window of vi_align_min_window_s
    # growing to vi_align_window_s (then sliding); taken once the newest velocity is known
    # this well. After vi_align_max_wait_s without, the rough start of a moving single camera
    # (speed unknown) stands in until the alignment, which goes on, solves (trying every 2 s
    # once as long again has passed, to bound its CPU on a long cruise); 0 turns it off
    vi_align_min_window_s: float = 1.0
    vi_align_window_s: float = 3.0
    vi_align_max_velocity_sigma_m_s: float = 0.3
    vi_align_max_iterations: int = 15
    vi_align_max_wait_s: float = 10.0
    # still: gyro spread and accelerometer spread over the init window below these
    still_gyro_std_rad_s: float = 0.01
    still_accel_std_m_s2: float = 0.1
    # a still frame pair's VO translation is zero within the VO's own noise (chi-square) and,
    # whatever that noise, below this bound (10 cm/s at 10 Hz)
    still_vo_translation_m: float = 0.01
    still_vo_max_sigma_m: float = 0.05
    # covers creeping below the translation bound, so a false "still" is not overconfident;
    # after still_settle_s of uninterrupted stillness the vehicle is parked: tighten
    zero_velocity_sigma_m_s: float = 0.02
    still_settle_s: float = 1.0
    settled_velocity_sigma_m_s: float = 0.005
    # pulling away: the mean specific force leaves its value at rest by more than this
    still_accel_change_m_s2: float = 0.04
    # accelerating: the mean specific force, less gravity at the estimated attitude and the
    # bias, above this is no rest whatever the camera says (a pitch error of 1 deg alone is
    # 0.17 m/s^2; a car pulling away, 1-3 m/s^2)
    still_max_accel_m_s2: float = 0.3
    vo_min_sigma: float = 1e-4
    # keyframes, with a front end that keeps tracks (every frame is one with the others): a
    # frame enters the window when the tracks moved this far since the last keyframe (median
    # angle of view), when less than this share of the keyframe's tracks is left, or after
    # this long; a frame between keyframes gets the IMU's prediction from the last one
    keyframe_parallax_rad: float = 0.02
    keyframe_min_tracked: float = 0.6
    keyframe_max_interval_s: float = 0.5
    # with IMU, never two keyframes closer than this: in a turn every frame passed the
    # parallax test, and windows of 13-16 keyframes (8 at the median) made the slowest
    # updates. 60 s day drive, stereo: ISAM2 update p99 15.3-19.5 -> 9.4-10.0 ms, mono
    # 23.6-26.2 -> 6.3-7.3 ms. Odometry ATE, stereo day / dusk / night / rain 0.253 / 0.434 /
    # 0.709 / 0.750 -> 0.252 / 0.405 / 0.701 / 0.662 m; mono day / night, seeds 1-4: 0.51 /
    # 0.57, 15.3 / 36.6, 1.41 / 7.96, 4.08 / 14.3 -> 0.68 / 0.81, 5.22 / 3.78, 0.66 / 5.26,
    # 2.51 / 2.79 m. Without IMU nothing else chains the frames: it does not apply (real
    # KITTI 01 head: 2.00 -> 2.23 m with it). Nor where the newest keyframe had too few
    # landmark observations to leave its pairwise pose out (midnight: the network's pose
    # is the measurement, and fewer keyframes lost it): hybrid midnight 5.03 -> 3.76 m, the
    # other four conditions and tracks to the last digit (the landmarks always carried)
    keyframe_min_interval_s: float = 0.15
    # IMU propagation bridges visual gaps this long (a turn the camera cannot follow) before
    # the pipeline gives up and resets
    max_imu_only_s: float = 2.0
    max_speed_m_s: float = 80.0
    max_gyro_bias_rad_s: float = 0.5
    max_accel_bias_m_s2: float = 2.0
    max_position_sigma_m: float = 1e3
    # GNSS: fixes are tied to the smoother's frame by a heading + offset fitted once the
    # vehicle has driven this far with fixes; a fix's sigma is never taken below the floor
    gnss_align_distance_m: float = 30.0
    gnss_min_sigma_m: float = 0.3
    gnss_max_time_offset_s: float = 0.06
    # A learned front end's translation scale errs slowly, over seconds, by more than its
    # per-pair covariance says (RelativePose.learned). With network_scale_sigma > 0 the
    # smoother estimates it: a state s per keyframe, the true translation read as (1 + s)
    # times the learned one, s a first-order Gauss-Markov process of this stationary
    # sigma and correlation time (backend.network_scale). A stereo rig's landmarks teach
    # it while they carry, the IMU without tracks; with one camera's tracks, or none
    # carrying, it holds. For a network whose scale is off by a steady factor (another
    # camera than it was trained on): a 20 % short network, simulated, was learned to 2 %
    # in 30 s, position error 3x smaller. With the demo network on the simulator's drives
    # it made hybrid worse on every held-out drive (README, session 30), so it is off.
    # 0: off
    network_scale_sigma: float = 0.0
    network_scale_time_s: float = 100.0
    # Where a learned front end carries the position alone (no landmarks carrying), the
    # published position covariance adds what its correlated length errors add: per
    # keyframe an error along its translation of network_drift_sigmas times that
    # translation's own along-track sigma, and network_drift_vertical times that in
    # height, correlated over network_drift_time_s (backend.network_drift: a consider
    # covariance, the estimate is untouched). Fitted on six midnight drives (demo network +
    # IMU, seeds 400-405: mean odometry position NEES 33 -> 2.6); held out, midnight
    # 430-435 192 -> 4.6, day / dusk / night / rain 5.2-11.1 -> 0.9-3.0 (README, session 32).
    # 0: off
    network_drift_sigmas: float = 0.12
    network_drift_vertical: float = 0.3
    network_drift_time_s: float = 4.0

    def validate(self):
        if self.factorization not in ('QR', 'CHOLESKY'):
            raise ConfigError(f'backend.factorization: {self.factorization!r} not in '
                              '(QR, CHOLESKY)')
        if self.mode not in BACKEND_MODES:
            raise ConfigError(f'backend.mode: {self.mode!r} not in {BACKEND_MODES}')
        _check_positive('backend', self, [f.name for f in dataclasses.fields(self)
                                          if f.name not in ('factorization', 'mode',
                                                            'vi_align_max_wait_s',
                                                            'network_scale_sigma',
                                                            'network_drift_sigmas',
                                                            'network_drift_vertical')])
        for name in ('network_scale_sigma', 'network_drift_sigmas', 'network_drift_vertical'):
            if getattr(self, name) < 0:
                raise ConfigError(f'backend.{name}: must be >= 0 (0: off), got '
                                  f'{getattr(self, name)}')
        if self.vi_align_max_wait_s < 0:
            raise ConfigError('backend.vi_align_max_wait_s: must be >= 0 (0: no alignment), '
                              f'got {self.vi_align_max_wait_s}')
        if self.keyframe_min_interval_s >= self.keyframe_max_interval_s:
            raise ConfigError('backend.keyframe_min_interval_s: must be below '
                              f'keyframe_max_interval_s ({self.keyframe_max_interval_s}), got '
                              f'{self.keyframe_min_interval_s}')
        if self.keyframe_min_tracked > 1:
            raise ConfigError('backend.keyframe_min_tracked: a share of the tracks, must be '
                              f'<= 1, got {self.keyframe_min_tracked}')


@dataclass(frozen=True)
class BrightVOConfig:
    """The whole configuration; sections are added by the modules that own them."""

    topics: TopicsConfig = field(default_factory=TopicsConfig)
    frames: FramesConfig = field(default_factory=FramesConfig)
    evaluation: EvaluationConfig = field(default_factory=EvaluationConfig)
    imu: ImuConfig = field(default_factory=ImuConfig)
    extrinsics: ExtrinsicsConfig = field(default_factory=ExtrinsicsConfig)
    backend: BackendConfig = field(default_factory=BackendConfig)
    network: NetworkConfig = field(default_factory=NetworkConfig)

    def validate(self):
        for f in dataclasses.fields(self):
            getattr(self, f.name).validate()
        return self


def _coerce(value, kind, where):
    """Check one YAML value against a field's type; ints are accepted where floats are."""
    if kind is float and isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    if kind in (str, float, int, bool) and type(value) is kind:
        return value
    if typing.get_origin(kind) is tuple and isinstance(value, (list, tuple)):
        if all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value):
            return tuple(float(v) for v in value)
        raise ConfigError(f'{where}: expected a list of numbers, got {value!r}')
    if typing.get_origin(kind) is tuple:
        raise ConfigError(f'{where}: expected a list of numbers, got {value!r}')
    raise ConfigError(f'{where}: expected {kind.__name__}, got {value!r}')


def _build(cls, values, prefix):
    if not isinstance(values, dict):
        raise ConfigError(f'{prefix or "config"}: expected a mapping, got {values!r}')
    fields = typing.get_type_hints(cls)
    kwargs = {}
    for key, value in values.items():
        where = f'{prefix}{key}'
        if key not in fields:
            raise ConfigError(f'{where}: unknown parameter (known: {", ".join(fields)})')
        kind = fields[key]
        if dataclasses.is_dataclass(kind):
            kwargs[key] = _build(kind, value, f'{where}.')
        else:
            kwargs[key] = _coerce(value, kind, where)
    return cls(**kwargs)


def _unflatten(values):
    """Turn ROS-style dotted keys ('topics.imu') into nested mappings."""
    nested = {}
    for key, value in values.items():
        parts = str(key).split('.')
        node = nested
        for part in parts[:-1]:
            node = node.setdefault(part, {})
            if not isinstance(node, dict):
                raise ConfigError(f'{key}: conflicts with a value set for {part!r}')
        if isinstance(value, dict):
            node.setdefault(parts[-1], {}).update(_unflatten(value))
        else:
            node[parts[-1]] = value
    return nested


def _ros_parameters(document):
    """Return the parameters of a ROS 2 params file, or the document itself when plain."""
    if isinstance(document, dict) and len(document) == 1:
        (only,) = document.values()
        if isinstance(only, dict) and 'ros__parameters' in only:
            return only['ros__parameters']
    return document


def config_from_dict(values):
    """Build and validate a BrightVOConfig from nested or dotted parameter names."""
    values = _ros_parameters(values) or {}
    if isinstance(values, dict):
        values = {k: v for k, v in values.items() if k not in NODE_ONLY_PARAMETERS}
    return _build(BrightVOConfig, _unflatten(values), '').validate()


def load_config(path):
    """Read a YAML config file; errors name the file."""
    path = Path(path)
    try:
        document = yaml.safe_load(path.read_text())
    except FileNotFoundError as err:
        raise ConfigError(f'{path}: config file not found') from err
    except yaml.YAMLError as err:
        raise ConfigError(f'{path}: not valid YAML ({err})') from err
    try:
        return config_from_dict(document)
    except ConfigError as err:
        raise ConfigError(f'{path}: {err}') from err


def flatten_config(config, prefix=''):
    """Map every leaf parameter's dotted name to its value (what the node declares)."""
    flat = {}
    for f in dataclasses.fields(config):
        value = getattr(config, f.name)
        if dataclasses.is_dataclass(value):
            flat.update(flatten_config(value, f'{prefix}{f.name}.'))
        else:
            flat[f'{prefix}{f.name}'] = value
    return flat
