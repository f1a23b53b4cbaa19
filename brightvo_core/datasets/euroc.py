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
EuRoC MAV / ASL layout (``mav0/``) as core types, for ``brightvo convert euroc``.

    mav0/cam0/data.csv          #timestamp [ns],filename
    mav0/cam0/data/<ns>.png     frames of the left camera
    mav0/cam0/sensor.yaml       intrinsics [fu, fv, cu, cv], distortion, resolution, T_BS
    mav0/imu0/data.csv          #timestamp [ns],w_RS_S_x..z [rad/s],a_RS_S_x..z [m/s^2]
    mav0/cam1/...               the right camera, the same way (optional)
    mav0/state_groundtruth_estimate0/data.csv   timestamp, p_RS_R_xyz, q_RS_wxyz, v, b_w, b_a
        (or groundtruth_tum.txt: t x y z qx qy qz qw, the same states as OpenVINS ships them)

The body frame is the dataset's (the IMU, as in EuRoC's own T_BS convention): T_body_cam is
cam0's T_BS and the IMU sits at the body origin. The cameras are not a rectified pair: their
rectification from both T_BS goes into the CameraInfos' R and P. Errors name file and line.
"""

from pathlib import Path

from brightvo_core.camera import rectify_stereo
from brightvo_core.errors import DatasetError
from brightvo_core.evaluation.trajectory import parse_floats, read_tum
from brightvo_core.geometry import invert_transform, make_transform, rotation_from_quat_xyzw
from brightvo_core.types import CameraIntrinsics, ImageFrame, ImuSample
import cv2
import numpy as np
import yaml


def _csv_rows(path, width):
    path = Path(path)
    if not path.exists():
        raise DatasetError(f'{path}: file not found')
    previous = None
    for number, line in enumerate(path.read_text().splitlines(), start=1):
        line = line.strip()
        if not line or line.startswith('#'):
            continue
        fields = [f.strip() for f in line.split(',')]
        if len(fields) != width:
            raise DatasetError(f'{path}:{number}: expected {width} comma-separated values, '
                               f'got {len(fields)}')
        try:
            t_ns = int(fields[0])
        except ValueError as err:
            raise DatasetError(f'{path}:{number}: timestamp {fields[0]!r} is not an integer '
                               'number of nanoseconds') from err
        if previous is not None and t_ns <= previous:
            raise DatasetError(f'{path}:{number}: timestamp {t_ns} does not increase')
        previous = t_ns
        yield number, t_ns, fields[1:]


def read_sensor_yaml(path):
    """Read a Kalibr/ASL sensor.yaml (its OpenCV %YAML:1.0 header tolerated) as a dict."""
    path = Path(path)
    try:
        text = path.read_text()
    except FileNotFoundError as err:
        raise DatasetError(f'{path}: file not found') from err
    lines = [line for line in text.splitlines() if not line.startswith('%YAML')]
    try:
        return yaml.safe_load('\n'.join(lines)) or {}
    except yaml.YAMLError as err:
        raise DatasetError(f'{path}: not valid YAML ({err})') from err


# the topics of EuRoC's own ROS bags: `brightvo convert euroc` writes them too, so that
# config/euroc.yaml reads both (the ground truth keeps the project's topic)
TOPICS = {'image': '/cam0/image_raw', 'camera_info': '/cam0/camera_info',
          'right_image': '/cam1/image_raw', 'right_camera_info': '/cam1/camera_info',
          'imu': '/imu0'}


class EurocSequence:
    """One ``mav0`` folder; the same reading interface as KittiSequence for the converter."""

    def __init__(self, mav0):
        self.root = Path(mav0)
        self.dir = self.root
        left, T_BS0, self._frames = _camera(self.root, 'cam0')
        self.stamps_ns = np.array([t for t, _ in self._frames], dtype=np.int64)
        self.T_body_cam = T_BS0
        self.T_body_imu = np.eye(4)
        self.right_intrinsics = None
        self._right = {}
        if (self.root / 'cam1').is_dir():
            right, T_BS1, frames = _camera(self.root, 'cam1')
            # not a rectified pair: its rectification goes into both CameraInfos (R, P), as
            # a ROS stereo calibration writes them; K and D stay the raw images'
            left, right = rectify_stereo(left, right, invert_transform(T_BS0) @ T_BS1)
            self.right_intrinsics = right
            self.T_body_cam_right = T_BS1
            self._right = dict(frames)
        self.intrinsics = left

    def __len__(self):
        return len(self._frames)

    def frames(self):
        """(left, right or None) per cam0 frame; a cam1 image of another stamp is not a pair."""
        for t_ns, path in self._frames:
            right = self._right.get(t_ns)
            yield (_read_frame(t_ns, path, 'cam0', self.root / 'cam0'),
                   None if right is None else _read_frame(t_ns, right, 'cam1',
                                                          self.root / 'cam1'))

    def imu(self):
        path = self.root / 'imu0' / 'data.csv'
        if not path.exists():
            return []
        return [ImuSample(t, v[:3], v[3:], 'imu0')
                for number, t, fields in _csv_rows(path, 7)
                for v in [parse_floats(fields, path, number)]]

    def ground_truth(self):
        """Body poses per cam0 frame, from the nearest ground-truth sample (None: no file)."""
        folder = self.root / 'state_groundtruth_estimate0'
        if (folder / 'data.csv').exists():
            path = folder / 'data.csv'
            rows = [(t, parse_floats(fields, path, number))
                    for number, t, fields in _csv_rows(path, 17)]
            stamps = np.array([t for t, _ in rows])
            poses = [_pose(v[:3], v[[4, 5, 6, 3]]) for _, v in rows]
        elif (folder / 'groundtruth_tum.txt').exists():
            # the same states as TUM lines (``t x y z qx qy qz qw``), as OpenVINS ships them
            truth = read_tum(folder / 'groundtruth_tum.txt')
            stamps, poses = truth.stamps_ns, list(truth.poses)
        else:
            return None
        out = []
        for t_ns in self.stamps_ns:
            i = int(np.clip(np.searchsorted(stamps, t_ns), 1, len(stamps) - 1))
            i = i if abs(stamps[i] - t_ns) < abs(stamps[i - 1] - t_ns) else i - 1
            out.append(poses[i])
        return out


def _pose(xyz, quat_xyzw):
    return make_transform(rotation_from_quat_xyzw(quat_xyzw), xyz)


def _camera(root, name):
    """(CameraIntrinsics, T_BS, [(t_ns, png path)]) of one ASL camera folder."""
    cam = root / name
    if not cam.is_dir():
        raise DatasetError(f'{cam}: no {name} folder (expected an ASL mav0 folder)')
    sensor = read_sensor_yaml(cam / 'sensor.yaml')
    try:
        fu, fv, cu, cv = (float(v) for v in sensor['intrinsics'])
        width, height = (int(v) for v in sensor['resolution'])
        T_BS = np.array(sensor['T_BS']['data'], float).reshape(4, 4)
    except (KeyError, TypeError, ValueError) as err:
        raise DatasetError(f'{cam / "sensor.yaml"}: missing or malformed intrinsics, '
                           f'resolution or T_BS ({err})') from err
    model, distortion = _ros_distortion(sensor, cam / 'sensor.yaml')
    intrinsics = CameraIntrinsics(width, height, fu, fv, cu, cv, model, distortion, name)
    frames = [(t, cam / 'data' / fields[0]) for _, t, fields in _csv_rows(cam / 'data.csv', 2)]
    if not frames:
        raise DatasetError(f'{cam / "data.csv"}: no frames')
    return intrinsics, T_BS, frames


def _ros_distortion(sensor, path):
    """Kalibr's model name and coefficients -> CameraInfo's (plumb_bob gets its k3 = 0)."""
    model = str(sensor.get('distortion_model', 'radial-tangential')).lower()
    d = tuple(float(v) for v in sensor.get('distortion_coefficients', ()))
    if model in ('radial-tangential', 'radtan', 'plumb_bob'):
        return 'plumb_bob', d + (0.0,) * (5 - len(d)) if len(d) == 4 else d
    if model in ('equidistant', 'fisheye'):
        return 'equidistant', d
    raise DatasetError(f'{path}: distortion_model {model!r} is not supported '
                       '(radial-tangential, equidistant)')


def _read_frame(t_ns, path, frame_id, cam_dir):
    image = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
    if image is None:
        raise DatasetError(f'{path}: missing or not a readable image (listed in '
                           f'{cam_dir / "data.csv"})')
    return ImageFrame(int(t_ns), image, 'mono8', frame_id)
