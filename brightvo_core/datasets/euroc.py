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
    mav0/state_groundtruth_estimate0/data.csv   timestamp, p_RS_R_xyz, q_RS_wxyz, v, b_w, b_a

The body frame is the dataset's (the IMU, as in EuRoC's own T_BS convention): T_body_cam is
cam0's T_BS and the IMU sits at the body origin. The cameras are not rectified, so only cam0
is converted (the stereo front end needs rectified pairs). Errors name file and line.
"""

from pathlib import Path

from brightvo_core.errors import DatasetError
from brightvo_core.evaluation.trajectory import parse_floats
from brightvo_core.geometry import make_transform, rotation_from_quat_xyzw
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
        cam = self.root / 'cam0'
        if not cam.is_dir():
            raise DatasetError(f'{cam}: no cam0 folder (expected an ASL mav0 folder)')
        sensor = read_sensor_yaml(cam / 'sensor.yaml')
        try:
            fu, fv, cu, cv = (float(v) for v in sensor['intrinsics'])
            width, height = (int(v) for v in sensor['resolution'])
            T_BS = np.array(sensor['T_BS']['data'], float).reshape(4, 4)
        except (KeyError, TypeError, ValueError) as err:
            raise DatasetError(f'{cam / "sensor.yaml"}: missing or malformed intrinsics, '
                               f'resolution or T_BS ({err})') from err
        self.intrinsics = CameraIntrinsics(
            width, height, fu, fv, cu, cv, sensor.get('distortion_model', 'radtan'),
            tuple(float(v) for v in sensor.get('distortion_coefficients', ())), 'cam0')
        self.right_intrinsics = None
        self.T_body_cam = T_BS
        self.T_body_imu = np.eye(4)
        self._frames = [(t, cam / 'data' / fields[0])
                        for _, t, fields in _csv_rows(cam / 'data.csv', 2)]
        if not self._frames:
            raise DatasetError(f'{cam / "data.csv"}: no frames')
        self.stamps_ns = np.array([t for t, _ in self._frames], dtype=np.int64)

    def __len__(self):
        return len(self._frames)

    def frames(self):
        for t_ns, path in self._frames:
            image = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
            if image is None:
                raise DatasetError(f'{path}: missing or not a readable image (listed in '
                                   f'{self.root / "cam0" / "data.csv"})')
            yield ImageFrame(int(t_ns), image, 'mono8', 'cam0'), None

    def imu(self):
        path = self.root / 'imu0' / 'data.csv'
        if not path.exists():
            return []
        return [ImuSample(t, v[:3], v[3:], 'imu0')
                for number, t, fields in _csv_rows(path, 7)
                for v in [parse_floats(fields, path, number)]]

    def ground_truth(self):
        """Body poses per camera frame, taken from the nearest ground-truth sample."""
        path = self.root / 'state_groundtruth_estimate0' / 'data.csv'
        if not path.exists():
            return None
        rows = [(t, parse_floats(fields, path, number))
                for number, t, fields in _csv_rows(path, 17)]
        stamps = np.array([t for t, _ in rows])
        poses = []
        for t_ns in self.stamps_ns:
            i = int(np.clip(np.searchsorted(stamps, t_ns), 1, len(stamps) - 1))
            i = i if abs(stamps[i] - t_ns) < abs(stamps[i - 1] - t_ns) else i - 1
            v = rows[i][1]
            x, y, z, qw, qx, qy, qz = v[:7]
            poses.append(make_transform(rotation_from_quat_xyzw([qx, qy, qz, qw]), [x, y, z]))
        return poses
