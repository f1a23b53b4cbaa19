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
Trajectories and their file formats: KITTI pose files (with optional times) and TUM files.

A Trajectory is N poses T_world_body with optional integer-nanosecond stamps. Readers raise
DatasetError naming the file and line; writers write atomically.
"""

from dataclasses import dataclass
import decimal
from pathlib import Path

from brightvo_core.errors import DatasetError
from brightvo_core.fileio import write_text_atomic
from brightvo_core.geometry import (
    invert_transform,
    quat_xyzw_from_rotation,
    rotation_from_quat_xyzw,
)
import numpy as np

# How far a file's rotation may be from orthonormal before we call the row broken. Estimates
# are printed with few digits, so this is loose; it catches swapped columns and garbage.
_ROTATION_TOL = 1e-2


@dataclass(frozen=True)
class Trajectory:
    """N poses T_world_body, shape (N, 4, 4), with stamps (N,) int ns or None (index only)."""

    poses: np.ndarray
    stamps_ns: np.ndarray | None = None

    def __post_init__(self):
        poses = np.array(self.poses, dtype=float, copy=True)
        if poses.ndim != 3 or poses.shape[1:] != (4, 4):
            raise ValueError(f'poses: expected shape (N, 4, 4), got {poses.shape}')
        poses.setflags(write=False)
        object.__setattr__(self, 'poses', poses)
        if self.stamps_ns is not None:
            stamps = np.array(self.stamps_ns, dtype=np.int64, copy=True)
            if stamps.shape != (len(poses),):
                raise ValueError(f'stamps_ns: expected {len(poses)} stamps, got {stamps.shape}')
            if np.any(np.diff(stamps) <= 0):
                raise ValueError('stamps_ns: must be strictly increasing')
            stamps.setflags(write=False)
            object.__setattr__(self, 'stamps_ns', stamps)

    def __len__(self):
        return len(self.poses)

    @property
    def positions(self):
        return self.poses[:, :3, 3]

    @property
    def distances_m(self):
        """Cumulative path length at each pose, starting at 0."""
        steps = np.linalg.norm(np.diff(self.positions, axis=0), axis=1)
        return np.concatenate([[0.0], np.cumsum(steps)])

    def subset(self, indices):
        indices = np.asarray(indices, dtype=int)
        stamps = None if self.stamps_ns is None else self.stamps_ns[indices]
        return Trajectory(self.poses[indices], stamps)

    def transformed(self, T_new_old, scale=1.0):
        """Express the trajectory in another frame: p' = s R p + t, orientations rotated."""
        poses = np.array(self.poses)
        poses[:, :3, 3] = scale * poses[:, :3, 3] @ T_new_old[:3, :3].T + T_new_old[:3, 3]
        poses[:, :3, :3] = T_new_old[:3, :3] @ poses[:, :3, :3]
        return Trajectory(poses, self.stamps_ns)


def seconds_to_ns(text):
    """Parse a decimal seconds string exactly into integer nanoseconds."""
    return int((decimal.Decimal(text) * 1_000_000_000).to_integral_value(decimal.ROUND_HALF_EVEN))


def ns_to_seconds_str(t_ns):
    """Integer nanoseconds -> seconds with 9 decimals, exactly."""
    sign = '-' if t_ns < 0 else ''
    seconds, nanos = divmod(abs(int(t_ns)), 1_000_000_000)
    return f'{sign}{seconds}.{nanos:09d}'


def data_lines(path):
    """Yield (line number, fields) for each non-empty, non-comment line of a text file."""
    path = Path(path)
    try:
        text = path.read_text()
    except FileNotFoundError as err:
        raise DatasetError(f'{path}: file not found') from err
    except (OSError, UnicodeDecodeError) as err:
        raise DatasetError(f'{path}: cannot read as text ({err})') from err
    for number, line in enumerate(text.splitlines(), start=1):
        stripped = line.strip()
        if stripped and not stripped.startswith('#'):
            yield number, stripped.replace(',', ' ').split()


def parse_floats(fields, path, number):
    """Parse one row's fields as finite floats; errors name the file and line."""
    try:
        values = np.array([float(f) for f in fields])
    except ValueError as err:
        raise DatasetError(f'{path}:{number}: not a number ({err})') from err
    if not np.all(np.isfinite(values)):
        raise DatasetError(f'{path}:{number}: NaN or inf value')
    return values


def _pose_from_row(values, path, number):
    T = np.eye(4)
    T[:3, :4] = values.reshape(3, 4)
    R = T[:3, :3]
    if np.abs(R @ R.T - np.eye(3)).max() > _ROTATION_TOL or np.linalg.det(R) < 0:
        raise DatasetError(f'{path}:{number}: rotation part is not a rotation matrix')
    return T


def _check_increasing(stamps, numbers, path):
    for i in range(1, len(stamps)):
        if stamps[i] <= stamps[i - 1]:
            raise DatasetError(f'{path}:{numbers[i]}: timestamp {ns_to_seconds_str(stamps[i])} '
                               f'does not increase (previous {ns_to_seconds_str(stamps[i - 1])})')


def read_times(path):
    """Read a KITTI times.txt (one timestamp in seconds per line) into an int ns array."""
    stamps, numbers = [], []
    for number, fields in data_lines(path):
        if len(fields) != 1:
            raise DatasetError(f'{path}:{number}: expected 1 value (seconds), got {len(fields)}')
        try:
            stamps.append(seconds_to_ns(fields[0]))
        except decimal.InvalidOperation as err:
            raise DatasetError(f'{path}:{number}: not a number: {fields[0]!r}') from err
        numbers.append(number)
    _check_increasing(stamps, numbers, path)
    return np.array(stamps, dtype=np.int64)


def read_kitti(path, times_path=None):
    """
    Read a KITTI pose file: 12 values per line (3x4 row-major [R|t]).

    Lines of 13 values carry the timestamp (seconds) first. ``times_path`` gives stamps from a
    separate times file, which must have one line per pose.
    """
    poses, stamps, numbers = [], [], []
    width = None
    for number, fields in data_lines(path):
        if width is None and len(fields) in (12, 13):
            width = len(fields)
        if len(fields) != width:
            raise DatasetError(f'{path}:{number}: expected {width or 12} values, got '
                               f'{len(fields)}')
        values = parse_floats(fields, path, number)
        if width == 13:
            stamps.append(seconds_to_ns(fields[0]))
            values = values[1:]
        poses.append(_pose_from_row(values, path, number))
        numbers.append(number)
    if not poses:
        raise DatasetError(f'{path}: no poses in file')
    if times_path is not None:
        stamps = read_times(times_path)
        if len(stamps) != len(poses):
            raise DatasetError(f'{times_path}: {len(stamps)} timestamps for {len(poses)} poses '
                               f'in {path}')
        return Trajectory(np.stack(poses), stamps)
    if stamps:
        _check_increasing(stamps, numbers, path)
        return Trajectory(np.stack(poses), stamps)
    return Trajectory(np.stack(poses))


def read_tum(path):
    """Read a TUM trajectory file: ``t x y z qx qy qz qw`` per line, '#' comments allowed."""
    poses, stamps, numbers = [], [], []
    for number, fields in data_lines(path):
        if len(fields) != 8:
            raise DatasetError(f'{path}:{number}: expected 8 values (t x y z qx qy qz qw), '
                               f'got {len(fields)}')
        values = parse_floats(fields, path, number)
        if np.linalg.norm(values[4:]) < 1e-6:
            raise DatasetError(f'{path}:{number}: zero quaternion')
        T = np.eye(4)
        T[:3, :3] = rotation_from_quat_xyzw(values[4:])
        T[:3, 3] = values[1:4]
        poses.append(T)
        stamps.append(seconds_to_ns(fields[0]))
        numbers.append(number)
    if not poses:
        raise DatasetError(f'{path}: no poses in file')
    _check_increasing(stamps, numbers, path)
    return Trajectory(np.stack(poses), stamps)


def read_trajectory(path, fmt):
    """Read a trajectory in 'kitti' or 'tum' format."""
    if fmt == 'kitti':
        return read_kitti(path)
    if fmt == 'tum':
        return read_tum(path)
    raise DatasetError(f'{path}: unknown trajectory format {fmt!r} (kitti, tum)')


def format_kitti(trajectory):
    rows = (' '.join(f'{v:.9e}' for v in T[:3, :4].reshape(-1)) for T in trajectory.poses)
    return '\n'.join(rows) + '\n'


def format_tum(trajectory):
    if trajectory.stamps_ns is None:
        raise DatasetError('a TUM file needs timestamps; this trajectory has none')
    rows = []
    for t_ns, T in zip(trajectory.stamps_ns, trajectory.poses, strict=True):
        q = quat_xyzw_from_rotation(T[:3, :3])
        values = ' '.join(f'{v:.9f}' for v in (*T[:3, 3], *q))
        rows.append(f'{ns_to_seconds_str(t_ns)} {values}')
    return '\n'.join(rows) + '\n'


def camera_trajectory(trajectory, T_body_cam):
    """
    Body poses -> the KITTI devkit's convention: camera poses in the first camera's frame.

    KITTI's poses/XX.txt (and its leaderboard) hold T_cam0_camI, so the first pose is the
    identity and z points forward; a body trajectory (x forward) is not comparable to it.
    """
    T_world_cam = trajectory.poses @ np.asarray(T_body_cam, float)
    first = invert_transform(T_world_cam[0])
    return Trajectory(first @ T_world_cam, trajectory.stamps_ns)


def write_kitti(trajectory, path, times_path=None):
    """Write a KITTI pose file (and, when given, its times file), atomically."""
    write_text_atomic(path, format_kitti(trajectory))
    if times_path is not None:
        if trajectory.stamps_ns is None:
            raise DatasetError(f'{times_path}: this trajectory has no timestamps to write')
        write_text_atomic(times_path, ''.join(f'{ns_to_seconds_str(t)}\n'
                                              for t in trajectory.stamps_ns))


def write_tum(trajectory, path):
    """Write a TUM trajectory file atomically."""
    write_text_atomic(path, format_tum(trajectory))
