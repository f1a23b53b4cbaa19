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
KITTI odometry and KiC4R sequences (KITTI layout, KiC4R adds an IMU file) as core types.

Layout: ``sequences/XX/image_N/*.png``, ``sequences/XX/times.txt``, ``sequences/XX/calib.txt``
(rows ``P0: ...`` to ``P3: ...``, 3x4 projections; KiC4R adds ``T_cam_imu: ...``), and
``poses/XX.txt`` (left camera poses in the first left camera frame, when the sequence has
ground truth). KiC4R's ``sequences/XX/imu.txt`` has one sample per line:
``t_s gyro_x gyro_y gyro_z accel_x accel_y accel_z`` (s, rad/s, m/s^2, IMU frame, '#' comments),
on the same clock as times.txt. Every problem is a DatasetError naming the file and line.
"""

from dataclasses import dataclass
from pathlib import Path

from brightvo_core.errors import DatasetError
from brightvo_core.evaluation.trajectory import data_lines, read_kitti, read_times, seconds_to_ns
from brightvo_core.geometry import invert_transform, make_transform, R_BODY_OPTICAL
from brightvo_core.types import CameraIntrinsics, ImageFrame, ImuSample
import cv2
import numpy as np

# KITTI odometry has no body frame: base_link is put at the left camera, REP-103 axes.
T_BODY_CAM_KITTI = make_transform(R_BODY_OPTICAL, np.zeros(3))


# KITTI depth maps (the depth benchmark's format): uint16 PNG, counts per metre, 0 = no depth
DEPTH_PNG_SCALE = 256.0


def depth_png(depth_m):
    """Depth in m -> a KITTI depth map (uint16); beyond its 255 m range counts as no depth."""
    scaled = np.round(np.asarray(depth_m, dtype=np.float64) * DEPTH_PNG_SCALE)
    return np.where((scaled > 0) & (scaled <= 65535), scaled, 0).astype(np.uint16)


def read_depth_png(path):
    """Read a KITTI depth map as depth in m (float64), 0 where none."""
    image = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if image is None or image.dtype != np.uint16 or image.ndim != 2:
        raise DatasetError(f'{path}: missing or not a one-channel uint16 depth PNG')
    return image.astype(np.float64) / DEPTH_PNG_SCALE


def read_calib(path):
    """Map row name -> values of a KITTI calib.txt ('P0: 12 numbers' per line)."""
    rows = {}
    path = Path(path)
    for number, fields in data_lines(path):
        name = fields[0].rstrip(':')
        try:
            rows[name] = np.array([float(v) for v in fields[1:]])
        except ValueError as err:
            raise DatasetError(f'{path}:{number}: not a number in row {name} ({err})') from err
        expected = (4, 5) if name.startswith('D') else (12,)
        if len(rows[name]) not in expected:
            raise DatasetError(f'{path}:{number}: row {name} has {len(rows[name])} values, '
                               f'expected {" or ".join(map(str, expected))}'
                               f'{"" if name.startswith("D") else " (3x4 row-major)"}')
    return rows


def intrinsics_from_projection(P, width, height, frame_id, left_P=None, distortion=None):
    """
    Build a camera's intrinsics from its P row; the baseline from Tx against the left one.

    ``distortion``: a D row (plumb_bob; KiC4R-style simulations write one, KITTI's rectified
    images have none).
    """
    P = P.reshape(3, 4)
    baseline = 0.0
    if left_P is not None:
        baseline = float((left_P.reshape(3, 4)[0, 3] - P[0, 3]) / P[0, 0])
    return CameraIntrinsics(width, height, P[0, 0], P[1, 1], P[0, 2], P[1, 2], 'plumb_bob',
                            () if distortion is None else tuple(distortion), frame_id,
                            max(baseline, 0.0), projection=tuple(P.reshape(-1)))


@dataclass
class KittiSequence:
    """One sequence of a KITTI-layout dataset; iterate frames with ``frames()``."""

    root: Path
    sequence: str
    camera: int = 0

    def __post_init__(self):
        self.root = Path(self.root)
        self.dir = self.root / 'sequences' / self.sequence
        if not self.dir.is_dir():
            raise DatasetError(f'{self.dir}: no such sequence folder (expected '
                               f'ROOT/sequences/{self.sequence})')
        self.image_dir = self.dir / f'image_{self.camera}'
        self.right_dir = self.dir / f'image_{self.camera + 1}'
        self.stamps_ns = read_times(self.dir / 'times.txt')
        self.images = sorted(self.image_dir.glob('*.png'))
        if not self.images:
            raise DatasetError(f'{self.image_dir}: no PNG images')
        if len(self.stamps_ns) != len(self.images):
            raise DatasetError(f'{self.dir / "times.txt"}: {len(self.stamps_ns)} timestamps for '
                               f'{len(self.images)} images in {self.image_dir}')
        self.calib = read_calib(self.dir / 'calib.txt')
        key = f'P{self.camera}'
        if key not in self.calib:
            raise DatasetError(f'{self.dir / "calib.txt"}: no {key} row (it has '
                               f'{", ".join(self.calib) or "none"})')
        first = self._read(self.images[0])
        height, width = first.shape[:2]
        self.intrinsics = intrinsics_from_projection(
            self.calib[key], width, height, f'camera_{self.camera}_optical',
            distortion=self.calib.get(f'D{self.camera}'))
        right_key = f'P{self.camera + 1}'
        self.right_intrinsics = None
        if self.right_dir.is_dir() and right_key in self.calib:
            self.right_intrinsics = intrinsics_from_projection(
                self.calib[right_key], width, height, f'camera_{self.camera + 1}_optical',
                self.calib[key], self.calib.get(f'D{self.camera + 1}'))

    def __len__(self):
        return len(self.images)

    @staticmethod
    def _read(path):
        image = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
        if image is None:
            raise DatasetError(f'{path}: missing or not a readable image')
        return image

    def _frame(self, i, path, frame_id):
        image = self._read(path)
        if image.ndim == 3:
            return ImageFrame(int(self.stamps_ns[i]), cv2.cvtColor(image, cv2.COLOR_BGR2RGB),
                              'rgb8', frame_id)
        encoding = 'mono16' if image.dtype == np.uint16 else 'mono8'
        return ImageFrame(int(self.stamps_ns[i]), image, encoding, frame_id)

    def frames(self):
        """Yield (left ImageFrame, right ImageFrame or None) in time order, one at a time."""
        for i, path in enumerate(self.images):
            left = self._frame(i, path, self.intrinsics.frame_id)
            right = None
            if self.right_intrinsics is not None:
                right_path = self.right_dir / path.name
                if not right_path.exists():
                    raise DatasetError(f'{right_path}: missing (its left image exists)')
                right = self._frame(i, right_path, self.right_intrinsics.frame_id)
            yield left, right

    def ground_truth(self):
        """T_world_body per frame (world = the first body pose), or None without poses."""
        path = self.root / 'poses' / f'{self.sequence}.txt'
        if not path.exists():
            return None
        poses = read_kitti(path)
        if len(poses) != len(self):
            raise DatasetError(f'{path}: {len(poses)} poses for {len(self)} frames')
        T_bc, T_cb = T_BODY_CAM_KITTI, invert_transform(T_BODY_CAM_KITTI)
        return [T_bc @ P @ T_cb for P in poses.poses]

    @property
    def T_body_cam(self):
        return T_BODY_CAM_KITTI

    @property
    def T_body_cam_right(self):
        """Return the right camera's pose: rectified, baseline_m along the left camera's x."""
        shift = make_transform(np.eye(3), [self.right_intrinsics.baseline_m, 0.0, 0.0])
        return T_BODY_CAM_KITTI @ shift

    def imu(self):
        """KiC4R: the IMU samples of imu.txt; plain KITTI odometry has none (empty list)."""
        path = self.dir / 'imu.txt'
        return read_imu_file(path) if path.exists() else []

    @property
    def T_body_imu(self):
        """From calib T_cam_imu (KiC4R), else None."""
        row = self.calib.get('T_cam_imu')
        if row is None:
            return None
        T_cam_imu = np.vstack([row.reshape(3, 4), [0, 0, 0, 1]])
        return self.T_body_cam @ T_cam_imu


def read_imu_file(path):
    """KiC4R imu.txt -> [ImuSample]; stamps must increase, values be finite."""
    samples, previous = [], None
    for number, fields in data_lines(path):
        if len(fields) != 7:
            raise DatasetError(f'{path}:{number}: expected 7 values (t_s gyro_xyz accel_xyz), '
                               f'got {len(fields)}')
        try:
            values = np.array([float(v) for v in fields[1:]])
            t_ns = seconds_to_ns(fields[0])
        except (ValueError, ArithmeticError) as err:
            raise DatasetError(f'{path}:{number}: not a number ({err})') from err
        if not np.all(np.isfinite(values)):
            raise DatasetError(f'{path}:{number}: NaN or inf value')
        if previous is not None and t_ns <= previous:
            raise DatasetError(f'{path}:{number}: timestamp {fields[0]} does not increase')
        previous = t_ns
        samples.append(ImuSample(t_ns, values[:3], values[3:], 'imu'))
    return samples
