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
Frozen value types passed between modules (sensor -> pipeline -> estimate -> output).

Time is integer nanoseconds (``t_ns``). Arrays are copied and made read-only on construction,
so a value can be shared between threads and never changes under its reader.
"""

from dataclasses import dataclass, field
import enum

from brightvo_core.geometry import check_transform, rotate_pose_covariance
import numpy as np


def _frozen(value, shape, name, dtype=float):
    """Return a read-only copy of value with the given shape, or raise ValueError naming it."""
    array = np.array(value, dtype=dtype, copy=True)
    if shape is not None and array.shape != shape:
        raise ValueError(f'{name}: expected shape {shape}, got {array.shape}')
    if array.dtype.kind == 'f' and not np.all(np.isfinite(array)):
        raise ValueError(f'{name}: contains NaN or inf')
    array.setflags(write=False)
    return array


def _check_time(t_ns, name='t_ns'):
    if not isinstance(t_ns, (int, np.integer)) or isinstance(t_ns, bool):
        raise TypeError(f'{name} must be an integer number of nanoseconds, got {t_ns!r}')


def _set(obj, name, value):
    # Frozen dataclasses only allow assignment through object.__setattr__ in __post_init__.
    object.__setattr__(obj, name, value)


IMAGE_ENCODINGS = ('mono8', 'mono16', 'rgb8')


@dataclass(frozen=True)
class ImageFrame:
    """
    One camera image: mono8/mono16 (H, W) or rgb8 (H, W, 3), stamped at exposure time.

    ``right``: the simultaneous image of a stereo partner camera (same encoding and size),
    when there is one.
    """

    t_ns: int
    image: np.ndarray
    encoding: str = 'mono8'
    frame_id: str = 'camera'
    right: np.ndarray | None = None

    def __post_init__(self):
        _check_time(self.t_ns)
        if self.encoding not in IMAGE_ENCODINGS:
            raise ValueError(f'encoding {self.encoding!r} is not one of {IMAGE_ENCODINGS}')
        dtype = np.uint16 if self.encoding == 'mono16' else np.uint8
        image = _frozen(self.image, None, 'image', dtype)
        channels = 3 if self.encoding == 'rgb8' else 1
        if image.ndim != (3 if channels == 3 else 2) or (channels == 3 and image.shape[2] != 3):
            raise ValueError(f'image of shape {image.shape} does not match {self.encoding}')
        _set(self, 'image', image)
        if self.right is not None:
            right = _frozen(self.right, image.shape, 'right', dtype)
            _set(self, 'right', right)

    def with_right(self, right):
        """Return this frame with its stereo partner's image attached."""
        return ImageFrame(self.t_ns, self.image, self.encoding, self.frame_id, right)

    @property
    def height(self):
        return self.image.shape[0]

    @property
    def width(self):
        return self.image.shape[1]


@dataclass(frozen=True)
class CameraIntrinsics:
    """Pinhole intrinsics and distortion of one camera (sensor_msgs/CameraInfo's content)."""

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float
    distortion_model: str = 'plumb_bob'
    distortion: tuple = ()
    frame_id: str = 'camera'
    # stereo: the right camera sits baseline_m along this camera's x axis (0: monocular)
    baseline_m: float = 0.0
    # CameraInfo's R (9, row-major) and P (12): the rectified camera; empty: R = I, P = [K | Tx]
    rectification: tuple = ()
    projection: tuple = ()

    def __post_init__(self):
        if self.width <= 0 or self.height <= 0:
            raise ValueError(f'image size must be positive, got {self.width}x{self.height}')
        if not (self.fx > 0 and self.fy > 0):
            raise ValueError(f'focal lengths must be positive, got fx={self.fx} fy={self.fy}')
        _set(self, 'distortion', tuple(float(d) for d in self.distortion))
        for name, size in (('rectification', 9), ('projection', 12)):
            values = tuple(float(v) for v in getattr(self, name))
            if values and (len(values) != size or not np.all(np.isfinite(values))):
                raise ValueError(f'{name}: expected {size} finite values, got {values}')
            _set(self, name, values)
        if self.projection and not self.projection[0] > 0:
            raise ValueError(f'projection: P[0, 0] must be positive, got {self.projection[0]}')

    @property
    def K(self):
        """3x3 camera matrix."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    @property
    def R(self):
        """3x3 rotation from this camera to its rectified frame (identity when not given)."""
        return np.array(self.rectification).reshape(3, 3) if self.rectification else np.eye(3)

    @property
    def P(self):
        """3x4 projection of the rectified camera (ROS: a right camera has Tx = -fx' B)."""
        if self.projection:
            return np.array(self.projection).reshape(3, 4)
        return np.hstack([self.K, [[-self.fx * self.baseline_m], [0.0], [0.0]]])

    @property
    def distorted(self):
        return any(d != 0.0 for d in self.distortion)


@dataclass(frozen=True)
class ImuSample:
    """One IMU reading in the IMU frame: angular rate (rad/s) and specific force (m/s^2)."""

    t_ns: int
    gyro_rad_s: np.ndarray
    accel_m_s2: np.ndarray
    frame_id: str = 'imu'

    def __post_init__(self):
        _check_time(self.t_ns)
        _set(self, 'gyro_rad_s', _frozen(self.gyro_rad_s, (3,), 'gyro_rad_s'))
        _set(self, 'accel_m_s2', _frozen(self.accel_m_s2, (3,), 'accel_m_s2'))


@dataclass(frozen=True)
class GnssFix:
    """A GNSS position fix (sensor_msgs/NavSatFix): WGS84 degrees, metres, ENU covariance."""

    t_ns: int
    latitude_deg: float
    longitude_deg: float
    altitude_m: float
    position_covariance_enu: np.ndarray = field(default_factory=lambda: np.eye(3))
    has_fix: bool = True
    frame_id: str = 'gnss'

    def __post_init__(self):
        _check_time(self.t_ns)
        if not (-90.0 <= self.latitude_deg <= 90.0 and -180.0 <= self.longitude_deg <= 180.0):
            raise ValueError(f'latitude/longitude out of range: {self.latitude_deg}, '
                             f'{self.longitude_deg}')
        _set(self, 'position_covariance_enu',
             _frozen(self.position_covariance_enu, (3, 3), 'position_covariance_enu'))


@dataclass(frozen=True)
class StampedTransform:
    """A transform T_parent_child at a time (tf2 message content, ground truth poses)."""

    t_ns: int
    parent_frame: str
    child_frame: str
    T_parent_child: np.ndarray

    def __post_init__(self):
        _check_time(self.t_ns)
        T = check_transform(self.T_parent_child, f'{self.parent_frame}->{self.child_frame}')
        _set(self, 'T_parent_child', _frozen(T, (4, 4), 'T_parent_child'))


@dataclass(frozen=True)
class OdometrySample:
    """A pose T_world_body at a time (ground truth or a recorded estimate), velocity optional."""

    t_ns: int
    T_world_body: np.ndarray
    velocity_world_m_s: np.ndarray | None = None
    frame_id: str = 'odom'
    child_frame_id: str = 'base_link'

    def __post_init__(self):
        _check_time(self.t_ns)
        _set(self, 'T_world_body',
             _frozen(check_transform(self.T_world_body, 'T_world_body'), (4, 4), 'T_world_body'))
        if self.velocity_world_m_s is not None:
            _set(self, 'velocity_world_m_s',
                 _frozen(self.velocity_world_m_s, (3,), 'velocity_world_m_s'))


@dataclass(frozen=True)
class RelativePose:
    """
    Front-end output: camera motion T_cprev_ccur between two frames.

    The covariance is in GTSAM tangent order [rotation, translation] (perturbation at
    T_cprev_ccur) because its only consumer is the smoother. ``metric`` False: a monocular
    front end knows the translation's direction only; the translation is then a unit vector
    and its covariance describes the direction (the smoother takes the length from the IMU).
    ``learned``: from a learned sensor model (the network), whose translation's scale errs
    slowly, over seconds, in a way its per-pair covariance cannot say; the smoother can
    estimate that scale (``backend.network_scale_sigma``).
    """

    t_prev_ns: int
    t_cur_ns: int
    T_cprev_ccur: np.ndarray
    covariance_rot_trans: np.ndarray
    metric: bool = True
    learned: bool = False

    def __post_init__(self):
        _check_time(self.t_prev_ns, 't_prev_ns')
        _check_time(self.t_cur_ns, 't_cur_ns')
        T = check_transform(self.T_cprev_ccur, 'T_cprev_ccur')
        _set(self, 'T_cprev_ccur', _frozen(T, (4, 4), 'T_cprev_ccur'))
        _set(self, 'covariance_rot_trans',
             _frozen(self.covariance_rot_trans, (6, 6), 'covariance_rot_trans'))


class EstimatorStatus(enum.Enum):
    """What the estimate is worth: consumers inflate or ignore it accordingly."""

    INITIALISING = 'initialising'
    TRACKING = 'tracking'
    VO_ONLY = 'vo_only'
    IMU_ONLY = 'imu_only'
    DEGRADED = 'degraded'
    RESET = 'reset'


@dataclass(frozen=True)
class StateEstimate:
    """
    The back end's estimate of the body at one time, in the gravity-aligned odom frame.

    ``T_world_body`` is the smoother's best estimate in its gravity-aligned world frame; it
    can jump when new measurements revise the past. ``T_odom_body`` is the REP-105 odom pose:
    the chain of the smoother's newest relative motions, continuous by construction (it may
    drift from T_world_body), which is what odometry and TF publish.
    ``pose_covariance_ros`` is 6x6 in ROS order [translation, rotation] in world axes; the
    smoother converts it once with geometry.covariance_gtsam_to_ros.
    ``twist_covariance_ros`` (body-frame [linear, angular]) is None where it is not known.
    ``odom_covariance_ros`` is the covariance of T_odom_body in odom axes (ROS order); by
    default pose_covariance_ros turned into them.
    """

    t_ns: int
    T_world_body: np.ndarray
    velocity_world_m_s: np.ndarray
    pose_covariance_ros: np.ndarray
    gyro_bias_rad_s: np.ndarray = field(default_factory=lambda: np.zeros(3))
    accel_bias_m_s2: np.ndarray = field(default_factory=lambda: np.zeros(3))
    status: EstimatorStatus = EstimatorStatus.TRACKING
    twist_covariance_ros: np.ndarray | None = None
    T_odom_body: np.ndarray | None = None
    odom_covariance_ros: np.ndarray | None = None

    def __post_init__(self):
        _check_time(self.t_ns)
        T = check_transform(self.T_world_body, 'T_world_body')
        _set(self, 'T_world_body', _frozen(T, (4, 4), 'T_world_body'))
        T_odom = (T if self.T_odom_body is None
                  else check_transform(self.T_odom_body, 'T_odom_body'))
        _set(self, 'T_odom_body', _frozen(T_odom, (4, 4), 'T_odom_body'))
        for name in ('velocity_world_m_s', 'gyro_bias_rad_s', 'accel_bias_m_s2'):
            _set(self, name, _frozen(getattr(self, name), (3,), name))
        _set(self, 'pose_covariance_ros',
             _frozen(self.pose_covariance_ros, (6, 6), 'pose_covariance_ros'))
        if self.twist_covariance_ros is not None:
            _set(self, 'twist_covariance_ros',
                 _frozen(self.twist_covariance_ros, (6, 6), 'twist_covariance_ros'))
        odom_cov = self.odom_covariance_ros
        if odom_cov is None:
            odom_cov = rotate_pose_covariance(T_odom[:3, :3] @ T[:3, :3].T,
                                              self.pose_covariance_ros)
        _set(self, 'odom_covariance_ros', _frozen(odom_cov, (6, 6), 'odom_covariance_ros'))
